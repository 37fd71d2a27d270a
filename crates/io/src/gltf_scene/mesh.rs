//! Meshes and materials: triangle primitives with their normals and UVs, base colour
//! factors and textures (with `KHR_texture_transform`), and emission (with
//! `KHR_materials_emissive_strength`).

use super::container::short_uri;
use super::{Loader, invalid, one_line};
use crate::error::Result;
use glam::{Affine3A, Mat2, Vec2, Vec3, Vec3A};
use gltf::accessor::Dimensions;
use gltf::mesh::{Mode, Semantic};
use gltf::texture::WrappingMode;
use mdwt_core::{Material, Mesh, Texture};
use serde_json::Value;
use std::sync::Arc;

const TEXTURE_TRANSFORM: &str = "KHR_texture_transform";
const EMISSIVE_STRENGTH: &str = "KHR_materials_emissive_strength";

/// Largest base colour texture loaded, in texels: 8192 × 8192, 1 GiB as linear f32
/// RGBA (twice that while it is converted).
const MAX_TEXELS: u64 = 1 << 26;

/// Where a texture's UVs come from: a `TEXCOORD_n` set and a transform.
#[derive(Clone, Copy, Debug, PartialEq)]
struct UvSource {
    set: u32,
    transform: UvTransform,
}

/// The affine UV map of `KHR_texture_transform`: `uv' = T · R · S · uv`, the matrices
/// exactly as the extension writes them (`R = [[cos r, sin r], [−sin r, cos r]]` in
/// rows).
#[derive(Clone, Copy, Debug, PartialEq)]
struct UvTransform {
    linear: Mat2,
    offset: Vec2,
}

impl UvTransform {
    const IDENTITY: UvTransform = UvTransform {
        linear: Mat2::IDENTITY,
        offset: Vec2::ZERO,
    };

    fn apply(&self, uv: Vec2) -> Vec2 {
        self.linear * uv + self.offset
    }

    /// The transform and the `texCoord` override of an extension object.
    fn parse(v: &Value) -> std::result::Result<(Self, Option<u32>), String> {
        let pair = |key: &str, default: Vec2| match v.get(key) {
            None => Ok(default),
            Some(x) => x
                .as_array()
                .filter(|a| a.len() == 2)
                .and_then(|a| Some(Vec2::new(a[0].as_f64()? as f32, a[1].as_f64()? as f32)))
                .filter(|p| p.is_finite())
                .ok_or_else(|| format!("`{key}` must be two finite numbers, not {x}")),
        };
        let offset = pair("offset", Vec2::ZERO)?;
        let scale = pair("scale", Vec2::ONE)?;
        let rotation = match v.get("rotation") {
            None => 0.0,
            Some(x) => x
                .as_f64()
                .map(|r| r as f32)
                .filter(|r| r.is_finite())
                .ok_or_else(|| format!("`rotation` must be a finite number, not {x}"))?,
        };
        let set = match v.get("texCoord") {
            None => None,
            Some(x) => Some(
                x.as_u64()
                    .and_then(|t| u32::try_from(t).ok())
                    .ok_or_else(|| format!("`texCoord` must be a whole number, not {x}"))?,
            ),
        };
        let (sin, cos) = rotation.sin_cos();
        // glam matrices are built from columns: the rows (cos, sin) and (−sin, cos).
        let rotate = Mat2::from_cols(Vec2::new(cos, -sin), Vec2::new(sin, cos));
        Ok((
            UvTransform {
                linear: rotate * Mat2::from_diagonal(scale),
                offset,
            },
            set,
        ))
    }
}

impl Loader<'_> {
    /// The base colour texture of an image, decoded and converted to linear RGBA.
    fn texture(&mut self, image: gltf::Image) -> Result<Arc<Texture>> {
        if let Some(t) = self.textures.get(&image.index()) {
            return Ok(t.clone());
        }
        let label = match image.name() {
            Some(n) => format!("image {} '{n}'", image.index()),
            None => format!("image {}", image.index()),
        };
        let origin = self.at(&label);
        let (bytes, source) = match image.source() {
            gltf::image::Source::View { view, .. } => (
                self.view_bytes(&view, &origin)?.to_vec(),
                format!("buffer view {}", view.index()),
            ),
            gltf::image::Source::Uri { uri, .. } => (
                self.read_uri(uri, &origin)?,
                format!("`{}`", short_uri(uri)),
            ),
        };
        let undecodable = |e: image::ImageError| {
            invalid(
                &origin,
                format!(
                    "cannot decode {source} as PNG or JPEG: {}",
                    one_line(&e.to_string())
                ),
            )
        };
        // A few kilobytes of PNG can claim any size: check it from the header before
        // anything is decoded.
        let (width, height) = image::ImageReader::new(std::io::Cursor::new(&bytes))
            .with_guessed_format()
            .map_err(image::ImageError::IoError)
            .and_then(|r| r.into_dimensions())
            .map_err(undecodable)?;
        if width as u64 * height as u64 > MAX_TEXELS {
            return Err(invalid(
                &origin,
                format!(
                    "{source} is a {width}x{height} image; textures of more than \
                     {MAX_TEXELS} texels (8192x8192) are not loaded"
                ),
            ));
        }
        let decoded = image::load_from_memory(&bytes).map_err(undecodable)?;
        let rgba = decoded.into_rgba32f();
        let (width, height) = rgba.dimensions();
        let texels = rgba
            .pixels()
            .map(|p| {
                let [r, g, b, a] = p.0;
                [srgb_to_linear(r), srgb_to_linear(g), srgb_to_linear(b), a]
            })
            .collect();
        let t = Arc::new(Texture {
            width,
            height,
            texels,
        });
        self.textures.insert(image.index(), t.clone());
        Ok(t)
    }

    pub(super) fn primitive(
        &mut self,
        prim: &gltf::Primitive,
        label: &str,
        world: &Affine3A,
    ) -> Result<()> {
        let origin = self.at(label);
        let mode = prim.mode();
        if mode != Mode::Triangles {
            self.warn(
                label,
                format!("mode {mode:?} skipped; only triangles are rendered"),
            );
            return Ok(());
        }
        let Some(pos_acc) = prim.get(&Semantic::Positions) else {
            self.warn(label, "has no POSITION attribute; skipped");
            return Ok(());
        };
        if prim.morph_targets().next().is_some() {
            self.warn(label, "morph targets ignored; the base shape is rendered");
        }
        let flat = self.read_floats(&pos_acc, Dimensions::Vec3, "POSITION", &origin)?;
        let positions: Vec<Vec3> = flat
            .chunks_exact(3)
            .map(|p| world.transform_point3(Vec3::new(p[0], p[1], p[2])))
            .collect();
        if positions.iter().any(|p| !p.is_finite()) {
            return Err(invalid(origin, "has non-finite vertex positions"));
        }
        let n = positions.len();
        let indices: Vec<u32> = match prim.indices() {
            Some(acc) => {
                let idx = self.read_indices(&acc, &origin)?;
                if let Some((k, &i)) = idx.iter().enumerate().find(|(_, i)| **i as usize >= n) {
                    return Err(invalid(
                        origin,
                        format!(
                            "index accessor {}: index {i} (element {k}) is out of range for \
                             {n} vertices",
                            acc.index()
                        ),
                    ));
                }
                idx
            }
            None => {
                let n32 = u32::try_from(n).map_err(|_| {
                    invalid(
                        &origin,
                        format!("{n} vertices are too many for 32-bit indices"),
                    )
                })?;
                (0..n32).collect()
            }
        };
        if indices.len() % 3 != 0 {
            return Err(invalid(
                origin,
                format!(
                    "{} indices do not make whole triangles (not a multiple of 3)",
                    indices.len()
                ),
            ));
        }
        if indices.is_empty() {
            self.warn(label, "has no triangles; skipped");
            return Ok(());
        }
        let flip = world.matrix3.determinant() < 0.0;
        let triangles = indices
            .chunks_exact(3)
            .map(|t| {
                if flip {
                    [t[0], t[2], t[1]]
                } else {
                    [t[0], t[1], t[2]]
                }
            })
            .collect();

        let (mut material, uv) = self.material(prim, label, &origin)?;
        // UVs are kept whenever the mesh has them (a host may texture it later); the
        // texture's transform applies only to the set the texture uses.
        let uv = uv.unwrap_or(UvSource {
            set: 0,
            transform: UvTransform::IDENTITY,
        });
        let uvs = match prim.get(&Semantic::TexCoords(uv.set)) {
            Some(acc) => {
                let what = format!("TEXCOORD_{}", uv.set);
                let flat = self.read_floats(&acc, Dimensions::Vec2, &what, &origin)?;
                if flat.len() / 2 != n {
                    return Err(invalid(
                        origin,
                        format!(
                            "{what} has {} elements but POSITION has {n}",
                            flat.len() / 2
                        ),
                    ));
                }
                // The transform is affine, so transforming the vertices' UVs is
                // transforming every interpolated UV.
                Some(
                    flat.chunks_exact(2)
                        .map(|c| uv.transform.apply(Vec2::new(c[0], c[1])))
                        .collect(),
                )
            }
            None => {
                if material.texture.is_some() {
                    self.warn(
                        label,
                        format!(
                            "base colour texture ignored: no TEXCOORD_{} attribute",
                            uv.set
                        ),
                    );
                    material.texture = None;
                }
                None
            }
        };
        let normals = match prim.get(&Semantic::Normals) {
            Some(acc) => Some(self.normals(&acc, world, n, label, &origin)?),
            None => None,
        };
        self.scene.meshes.push(Mesh {
            positions,
            triangles,
            uvs,
            normals,
            material,
        });
        Ok(())
    }

    /// The `NORMAL`s of a primitive in world space: multiplied by the inverse
    /// transpose of the node's linear part (normals stay perpendicular to surfaces
    /// under non-uniform scale and shear) and normalised. A zero normal stays zero, so
    /// that shading falls back to the triangle's geometric normal there.
    fn normals(
        &mut self,
        acc: &gltf::Accessor,
        world: &Affine3A,
        n: usize,
        label: &str,
        origin: &str,
    ) -> Result<Vec<Vec3>> {
        let flat = self.read_floats(acc, Dimensions::Vec3, "NORMAL", origin)?;
        if flat.len() / 3 != n {
            return Err(invalid(
                origin,
                format!(
                    "NORMAL has {} elements but POSITION has {n}",
                    flat.len() / 3
                ),
            ));
        }
        if flat.iter().any(|x| !x.is_finite()) {
            return Err(invalid(origin, "has non-finite NORMAL values"));
        }
        // The inverse exists where it matters: a singular node transform flattens the
        // mesh, whose triangles then have no area to hit.
        let normal_matrix = world.matrix3.inverse().transpose();
        let mut zero = 0;
        let normals: Vec<Vec3> = flat
            .chunks_exact(3)
            .map(|c| {
                let v = Vec3::from(normal_matrix * Vec3A::new(c[0], c[1], c[2]));
                let v = v.normalize_or_zero();
                zero += usize::from(v == Vec3::ZERO);
                v
            })
            .collect();
        if zero > 0 {
            self.warn(
                label,
                format!("{zero} zero-length normals; those vertices are shaded flat"),
            );
        }
        Ok(normals)
    }

    /// The material of a primitive, and where its base colour texture's UVs come
    /// from.
    fn material(
        &mut self,
        prim: &gltf::Primitive,
        label: &str,
        origin: &str,
    ) -> Result<(Material, Option<UvSource>)> {
        let gm = prim.material();
        let mut material = Material::default();
        if gm.index().is_none() {
            return Ok((material, None));
        }
        let pbr = gm.pbr_metallic_roughness();
        let [r, g, b, _] = pbr.base_color_factor();
        let c = Vec3::new(r, g, b);
        if !c.is_finite() {
            return Err(invalid(origin, "baseColorFactor must be finite"));
        }
        let clamped = c.clamp(Vec3::ZERO, Vec3::ONE);
        if clamped != c {
            self.warn(
                label,
                format!("baseColorFactor {:?} clamped to [0, 1]", c.to_array()),
            );
        }
        material.base_color = clamped;
        material.emissive = self.emission(&gm, label, origin)?;
        let Some(info) = pbr.base_color_texture() else {
            return Ok((material, None));
        };
        let tex = info.texture();
        let sampler = tex.sampler();
        if sampler.wrap_s() != WrappingMode::Repeat || sampler.wrap_t() != WrappingMode::Repeat {
            self.warn(
                label,
                "texture sampler wrap modes other than REPEAT are sampled with REPEAT",
            );
        }
        let mut uv = UvSource {
            set: info.tex_coord(),
            transform: UvTransform::IDENTITY,
        };
        if let Some(t) = info.extension_value(TEXTURE_TRANSFORM) {
            let (transform, set) = UvTransform::parse(t).map_err(|e| {
                invalid(
                    origin,
                    format!("base colour texture: {TEXTURE_TRANSFORM}: {e}"),
                )
            })?;
            uv.transform = transform;
            uv.set = set.unwrap_or(uv.set);
        }
        material.texture = Some(self.texture(tex.source())?);
        Ok((material, Some(uv)))
    }

    /// `emissiveFactor` × `KHR_materials_emissive_strength` (what an emissive surface
    /// does is [`Material::emissive`]); an emissive texture is not read.
    fn emission(&mut self, gm: &gltf::Material, label: &str, origin: &str) -> Result<Vec3> {
        let factor = Vec3::from_array(gm.emissive_factor());
        if !(factor.is_finite() && factor.min_element() >= 0.0) {
            return Err(invalid(
                origin,
                format!(
                    "emissiveFactor {:?} must be finite and non-negative",
                    factor.to_array()
                ),
            ));
        }
        let strength = match gm.extension_value(EMISSIVE_STRENGTH) {
            None => 1.0,
            Some(v) => {
                let s = v.get("emissiveStrength");
                s.map_or(Some(1.0), |s| s.as_f64().map(|x| x as f32))
                    .filter(|s| s.is_finite() && *s >= 0.0)
                    .ok_or_else(|| {
                        invalid(
                            origin,
                            format!(
                                "{EMISSIVE_STRENGTH}: emissiveStrength must be a finite \
                                 number ≥ 0, not {}",
                                s.unwrap_or(&Value::Null)
                            ),
                        )
                    })?
            }
        };
        let e = factor * strength;
        if !e.is_finite() {
            return Err(invalid(
                origin,
                format!("emissiveFactor × emissiveStrength {e} is not finite"),
            ));
        }
        if gm.emissive_texture().is_some() && e != Vec3::ZERO {
            self.warn(
                label,
                "emissive texture ignored; the surface emits emissiveFactor uniformly",
            );
        }
        Ok(e)
    }
}

/// The sRGB transfer function inverted: encoded value in `[0, 1]` to linear.
pub(super) fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}
