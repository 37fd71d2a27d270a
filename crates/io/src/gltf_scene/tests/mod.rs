//! Tests of the glTF loader: [`Fixture`] writes a small scene (a two-channel volume
//! node, a quad, a camera, two lights and settings) as `.gltf` with an external or
//! embedded buffer or as `.glb`; each test edits its JSON.

mod errors;
mod exporters;
mod scene;

use super::*;
use crate::raw::write_raw;
use glam::Vec3;
use mdwt_core::VoxelData;
use serde_json::{Value, json};
use std::f32::consts::FRAC_1_SQRT_2 as S;
use std::path::PathBuf;

pub(super) fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

pub(super) fn u16_bytes(v: &[u16]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

pub(super) fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

pub(super) fn png_bytes(w: u32, h: u32, rgba: Vec<u8>) -> Vec<u8> {
    let img = image::RgbaImage::from_raw(w, h, rgba).unwrap();
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

fn glb(json: &Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).unwrap();
    while j.len() % 4 != 0 {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while b.len() % 4 != 0 {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&b);
    out
}

/// The scene of test (a): a TRS volume node, a textured-ready quad, a camera, a
/// directional and a point light and render settings; the buffer is attached by
/// one of the `write_*` methods.
pub(super) struct Fixture {
    dir: tempfile::TempDir,
    pub(super) doc: Value,
    bin: Vec<u8>,
    views: Vec<Value>,
}

impl Fixture {
    pub(super) fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let vals: Vec<f32> = (0..24).map(|i| i as f32).collect();
        write_raw(
            &dir.path().join("dens_2x3x4_float32.raw"),
            &VoxelData::F32(vals.into()),
        )
        .unwrap();
        write_raw(
            &dir.path().join("mask_2x3x4_uint8.raw"),
            &VoxelData::U8(vec![1; 24].into()),
        )
        .unwrap();
        let mut f = Fixture {
            dir,
            doc: Value::Null,
            bin: Vec::new(),
            views: Vec::new(),
        };
        let pos = f.push_view(&f32_bytes(&[
            0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0,
        ]));
        let uv = f.push_view(&f32_bytes(&[0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0]));
        let idx = f.push_view(&u16_bytes(&[0, 1, 2, 0, 2, 3]));
        f.doc = json!({
            "asset": { "version": "2.0" },
            "extensionsUsed": ["MDWT_volume", "KHR_lights_punctual"],
            "extensionsRequired": ["MDWT_volume", "KHR_lights_punctual"],
            "extensions": { "KHR_lights_punctual": { "lights": [
                { "type": "directional", "color": [1.0, 0.5, 0.25], "intensity": 2.0 },
                { "type": "point", "color": [1.0, 1.0, 1.0], "intensity": 10.0 } ] } },
            "extras": { "mdwt": { "background": [0.1, 0.2, 0.3], "ambient": 0.25,
                                  "unit_distance": 2.5 } },
            "scene": 0,
            "scenes": [ { "nodes": [0, 1, 2, 3, 4] } ],
            "nodes": [
                { "name": "volume", "translation": [1.0, 2.0, 3.0],
                  "rotation": [0.0, 0.0, S, S], "scale": [2.0, 1.0, 0.5],
                  "extensions": { "MDWT_volume": {
                      "channels": [
                          { "uri": "dens_2x3x4_float32.raw",
                            "transfer_function": { "color": [[0, 1, 0, 0]],
                                                   "opacity": [[0, 0], [1, 1]] } },
                          { "uri": "mask_2x3x4_uint8.raw" } ],
                      "macrocell_size": 4 } } },
                { "name": "quad", "mesh": 0, "translation": [0.0, 0.0, -5.0] },
                { "name": "cam", "camera": 0, "translation": [0.0, 0.0, 10.0],
                  "rotation": [0.0, S, 0.0, S] },
                { "name": "sun", "rotation": [-S, 0.0, 0.0, S],
                  "extensions": { "KHR_lights_punctual": { "light": 0 } } },
                { "name": "bulb", "translation": [0.0, 5.0, 0.0],
                  "extensions": { "KHR_lights_punctual": { "light": 1 } } } ],
            "cameras": [ { "type": "perspective",
                           "perspective": { "yfov": 0.8, "znear": 0.1 } } ],
            "meshes": [ { "primitives": [ {
                "attributes": { "POSITION": 0, "TEXCOORD_0": 1 },
                "indices": 2, "material": 0 } ] } ],
            "materials": [ { "pbrMetallicRoughness": {
                "baseColorFactor": [0.2, 0.4, 0.6, 1.0] } } ],
            "accessors": [
                { "bufferView": pos, "componentType": 5126, "count": 4, "type": "VEC3",
                  "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0] },
                { "bufferView": uv, "componentType": 5126, "count": 4, "type": "VEC2" },
                { "bufferView": idx, "componentType": 5123, "count": 6, "type": "SCALAR" } ]
        });
        f
    }

    pub(super) fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    pub(super) fn push_view(&mut self, bytes: &[u8]) -> usize {
        while self.bin.len() % 4 != 0 {
            self.bin.push(0);
        }
        self.views
            .push(json!({ "buffer": 0, "byteOffset": self.bin.len(),
                                "byteLength": bytes.len() }));
        self.bin.extend_from_slice(bytes);
        self.views.len() - 1
    }

    pub(super) fn finish(&mut self, uri: Option<String>) {
        self.doc["bufferViews"] = json!(self.views);
        let mut buffer = json!({ "byteLength": self.bin.len() });
        if let Some(uri) = uri {
            buffer["uri"] = json!(uri);
        }
        self.doc["buffers"] = json!([buffer]);
    }

    /// `.gltf` with the buffer in `scene.bin`.
    pub(super) fn write_external(&mut self) -> PathBuf {
        self.finish(Some("scene.bin".into()));
        std::fs::write(self.path("scene.bin"), &self.bin).unwrap();
        self.write_json("scene.gltf")
    }

    pub(super) fn write_embedded(&mut self) -> PathBuf {
        let uri = format!("data:application/octet-stream;base64,{}", base64(&self.bin));
        self.finish(Some(uri));
        self.write_json("embedded.gltf")
    }

    pub(super) fn write_glb(&mut self) -> PathBuf {
        self.finish(None);
        let p = self.path("scene.glb");
        std::fs::write(&p, glb(&self.doc, &self.bin)).unwrap();
        p
    }

    pub(super) fn write_json(&self, name: &str) -> PathBuf {
        let p = self.path(name);
        std::fs::write(&p, serde_json::to_string_pretty(&self.doc).unwrap()).unwrap();
        p
    }
}

pub(super) fn push(array: &mut Value, v: Value) {
    array.as_array_mut().unwrap().push(v);
}

pub(super) fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).length() < 1e-5
}

/// Loads the fixture after `edit` and returns the error message.
pub(super) fn error_of(edit: impl FnOnce(&mut Fixture)) -> (String, String) {
    let mut f = Fixture::new();
    edit(&mut f);
    let p = f.write_external();
    let e = load_gltf_scene(&p).unwrap_err().to_string();
    assert!(!e.contains('\n'), "{e}");
    assert!(e.starts_with(&p.display().to_string()), "{e}");
    (e, p.display().to_string())
}
