//! The node hierarchy: world transforms, what each node carries, and volume
//! instances (`MDWT_volume`).

use super::{Loader, VOLUME_EXTENSION, VolumeKey, invalid, node_label};
use crate::error::{IoError, Result};
use crate::manifest::{VolumeSpec, load_volume_spec};
use glam::{Affine3A, Mat4, Quat, Vec3};
use gltf::Node;
use mdwt_core::VolumeInstance;
use mdwt_core::colormap::default_for_channel;
use serde_json::Value;
use std::sync::Arc;

impl Loader<'_> {
    pub(super) fn walk(&mut self) -> Result<()> {
        let doc = self.doc;
        let roots: Vec<Node> = match doc.default_scene().or_else(|| doc.scenes().next()) {
            Some(scene) => scene.nodes().collect(),
            None => {
                let mut is_child = vec![false; doc.nodes().len()];
                for n in doc.nodes() {
                    for c in n.children() {
                        is_child[c.index()] = true;
                    }
                }
                doc.nodes().filter(|n| !is_child[n.index()]).collect()
            }
        };
        let mut visited = vec![false; doc.nodes().len()];
        // Depth first, children in order, without recursion (hierarchies may be deep).
        let mut stack: Vec<(Node, Affine3A)> = roots
            .into_iter()
            .rev()
            .map(|n| (n, Affine3A::IDENTITY))
            .collect();
        while let Some((node, parent)) = stack.pop() {
            let label = node_label(&node);
            if std::mem::replace(&mut visited[node.index()], true) {
                return Err(invalid(
                    self.at(&label),
                    "is reached twice in the node hierarchy (a cycle, or a node with two \
                     parents)",
                ));
            }
            let world = parent * self.local_transform(&node, &label)?;
            self.visit(&node, &label, &world)?;
            let children: Vec<Node> = node.children().collect();
            stack.extend(children.into_iter().rev().map(|c| (c, world)));
        }
        if self.scene.instances.is_empty() && self.scene.meshes.is_empty() {
            self.warn(
                "scene",
                "holds no MDWT_volume node and no mesh; nothing to render",
            );
        }
        Ok(())
    }

    fn local_transform(&self, node: &Node, label: &str) -> Result<Affine3A> {
        let origin = self.at(label);
        match node.transform() {
            gltf::scene::Transform::Matrix { matrix } => {
                let m = Mat4::from_cols_array_2d(&matrix);
                if !m.is_finite() {
                    return Err(invalid(origin, "matrix has non-finite entries"));
                }
                let row3 = m.row(3);
                let tol = 1e-6 * (1.0 + row3.abs().max_element());
                if (row3 - glam::Vec4::W).abs().max_element() > tol {
                    return Err(invalid(
                        origin,
                        format!(
                            "matrix is projective (last row {:?}); only affine transforms are \
                             allowed",
                            row3.to_array()
                        ),
                    ));
                }
                Ok(Affine3A::from_mat4(m))
            }
            gltf::scene::Transform::Decomposed {
                translation,
                rotation,
                scale,
            } => {
                let (t, s) = (Vec3::from_array(translation), Vec3::from_array(scale));
                let q = Quat::from_array(rotation);
                if !(t.is_finite() && s.is_finite() && q.is_finite()) {
                    return Err(invalid(
                        origin,
                        "translation, rotation and scale must be finite",
                    ));
                }
                if q.length() < 1e-6 {
                    return Err(invalid(origin, "rotation quaternion is zero"));
                }
                Ok(Affine3A::from_scale_rotation_translation(
                    s,
                    q.normalize(),
                    t,
                ))
            }
        }
    }

    fn visit(&mut self, node: &Node, label: &str, world: &Affine3A) -> Result<()> {
        if let Some(spec) = node.extension_value(VOLUME_EXTENSION) {
            self.volume(spec, label, world)?;
        }
        if let Some(mesh) = node.mesh() {
            if node.skin().is_some() {
                self.warn(label, "skin ignored; the mesh is rendered in its bind pose");
            }
            for prim in mesh.primitives() {
                self.primitive(
                    &prim,
                    &format!("{label} mesh {} primitive {}", mesh.index(), prim.index()),
                    world,
                )?;
            }
        }
        if let Some(cam) = node.camera() {
            self.camera(cam.index(), node.index(), label, world)?;
        }
        if let Some(light) = node.light() {
            self.light(&light, label, world)?;
        }
        Ok(())
    }

    fn volume(&mut self, value: &Value, label: &str, world: &Affine3A) -> Result<()> {
        let origin = self.at(label);
        let spec: VolumeSpec =
            serde_json::from_value(value.clone()).map_err(|source| IoError::Json {
                origin: format!("{origin}: {VOLUME_EXTENSION}"),
                what: "not a volume description",
                line: 0,
                column: 0,
                source,
            })?;
        let det = world.matrix3.determinant();
        if !(det.is_finite() && det.abs() > f32::MIN_POSITIVE) {
            return Err(invalid(
                &origin,
                format!(
                    "the node's world transform is singular (determinant {det}); a volume \
                     needs an invertible transform"
                ),
            ));
        }
        let loaded =
            load_volume_spec(&spec, &self.base, &origin, &mut self.cache).map_err(|e| {
                if e.to_string().starts_with(&origin) {
                    e
                } else {
                    IoError::InScene {
                        origin: origin.clone(),
                        source: Box::new(e),
                    }
                }
            })?;
        self.warnings.extend(loaded.warnings);
        let v = loaded.volume;
        let key: VolumeKey = (
            v.channels()
                .iter()
                .map(|c| Arc::as_ptr(c) as usize)
                .collect(),
            v.dims().to_array(),
            v.spacing().to_array().map(f32::to_bits),
        );
        let volume = self
            .volumes
            .entry(key)
            .or_insert_with(|| Arc::new(v))
            .clone();
        let transfer_functions = loaded
            .transfer_functions
            .into_iter()
            .enumerate()
            .map(|(i, tf)| tf.unwrap_or_else(|| default_for_channel(i)))
            .collect();
        self.scene.instances.push(VolumeInstance {
            volume,
            transfer_functions,
            // A file that places its own voxels (NIfTI sform, NRRD space directions,
            // VTK origin) puts the volume into its own frame; the node places that
            // frame in the scene. Raw files are placed by the identity.
            transform: *world * loaded.transform,
            macrocell_size: loaded.macrocell_size,
            unit_distance: loaded.unit_distance,
        });
        Ok(())
    }
}
