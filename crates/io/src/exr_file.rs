//! EXR output (SPEC section 6): 32-bit float RGBA, unclamped, with the image's extra
//! layers (depth, channel id, samples, …) as further single-float channels.

use crate::error::{IoError, Result};
use crate::image_file::check_pixels;
use exr::prelude::{
    AnyChannel, AnyChannels, Encoding, FlatSamples, LayerAttributes, ReadChannels, ReadLayers,
    SmallVec, Text, WritableImage,
};
use mdwt_core::Image;
use mdwt_core::image::Layer;
use std::path::Path;

const RGBA: [&str; 4] = ["R", "G", "B", "A"];

fn exr_error(path: &Path) -> impl FnOnce(exr::error::Error) -> IoError + '_ {
    move |source| IoError::Exr {
        path: path.to_path_buf(),
        source,
    }
}

fn layout_error(path: &Path, problem: String) -> IoError {
    IoError::ImageLayout {
        path: path.to_path_buf(),
        problem,
    }
}

/// Writes `image` as a one-part EXR: channels `R, G, B, A` and one channel per image
/// layer named after it, all 32-bit float, ZIP-compressed scan lines.
pub fn write_exr(path: &Path, image: &Image) -> Result<()> {
    check_pixels(path, image)?;
    let mut channels: SmallVec<[AnyChannel<FlatSamples>; 4]> = RGBA
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let values = image.pixels.iter().map(|p| p[k]).collect();
            AnyChannel::new(*name, FlatSamples::F32(values))
        })
        .collect();
    for layer in &image.layers {
        channels.push(layer_channel(path, layer, image.pixels.len(), &channels)?);
    }
    let size = (image.width as usize, image.height as usize);
    let layer = exr::image::Layer::new(
        size,
        LayerAttributes::default(),
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(channels),
    );
    exr::image::Image::from_layer(layer)
        .write()
        .to_file(path)
        .map_err(exr_error(path))
}

/// The EXR channel of an image layer, refusing what the format or a reader could not
/// tell apart: wrong lengths, empty or non-Latin-1 names, names already taken.
fn layer_channel(
    path: &Path,
    layer: &Layer,
    pixels: usize,
    taken: &[AnyChannel<FlatSamples>],
) -> Result<AnyChannel<FlatSamples>> {
    if layer.values.len() != pixels {
        return Err(layout_error(
            path,
            format!(
                "layer `{}` has {} values but the image has {pixels} pixels",
                layer.name,
                layer.values.len()
            ),
        ));
    }
    let name = Text::new_or_none(&layer.name)
        .filter(|t| !t.as_slice().is_empty() && !t.as_slice().contains(&0))
        .ok_or_else(|| {
            layout_error(
                path,
                format!("`{}` cannot be an EXR channel name", layer.name),
            )
        })?;
    if taken.iter().any(|c| c.name == name) {
        return Err(layout_error(
            path,
            format!("two channels would be named `{}`", layer.name),
        ));
    }
    Ok(AnyChannel::new(
        name,
        FlatSamples::F32(layer.values.clone()),
    ))
}

/// Reads the first layer of an EXR: `R, G, B` (required) and `A` (1 where absent) as
/// pixels, every other channel as an image layer, in the file's (alphabetical) order.
pub fn read_exr_rgba(path: &Path) -> Result<Image> {
    let file = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(exr_error(path))?;
    let layer = file.layer_data;
    let (w, h) = (layer.size.width(), layer.size.height());
    let too_big = || layout_error(path, format!("{w}x{h} pixels is too large"));
    let mut image = Image::new(
        u32::try_from(w).map_err(|_| too_big())?,
        u32::try_from(h).map_err(|_| too_big())?,
    );
    image.pixels.iter_mut().for_each(|p| p[3] = 1.0);
    let mut found = [false; 4];
    for channel in &layer.channel_data.list {
        let name = channel.name.to_string();
        let values = channel.sample_data.values_as_f32();
        match RGBA.iter().position(|&c| c == name) {
            Some(k) => {
                found[k] = true;
                for (p, v) in image.pixels.iter_mut().zip(values) {
                    p[k] = v;
                }
            }
            None => image.layers.push(Layer {
                name,
                values: values.collect(),
            }),
        }
    }
    if !found[..3].iter().all(|&f| f) {
        return Err(layout_error(
            path,
            "the first EXR layer has no R, G and B channels".to_string(),
        ));
    }
    Ok(image)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exr_round_trips_unclamped_with_layers() {
        let dir = tempfile::TempDir::new().unwrap();
        let mut im = Image::new(3, 2);
        for (i, p) in im.pixels.iter_mut().enumerate() {
            *p = [i as f32 * 0.7 - 1.0, 2.5, 1e-8, 0.5 + i as f32];
        }
        im.pixels[4] = [f32::INFINITY, f32::NAN, -0.0, 1.0];
        let depth: Vec<f32> = (0..6).map(|i| i as f32 * 10.0).collect();
        let channel: Vec<f32> = vec![0.0, 1.0, 2.0, -1.0, 0.0, 1.0];
        // Not in alphabetical order, which is how they come back.
        im.layers.push(Layer {
            name: "samples".into(),
            values: vec![16.0; 6],
        });
        im.layers.push(Layer {
            name: "depth".into(),
            values: depth.clone(),
        });
        im.layers.push(Layer {
            name: "channel".into(),
            values: channel.clone(),
        });
        let path = dir.path().join("t.exr");
        write_exr(&path, &im).unwrap();
        let back = read_exr_rgba(&path).unwrap();
        assert_eq!((back.width, back.height), (3, 2));
        for (a, b) in im.pixels.iter().zip(&back.pixels) {
            for k in 0..4 {
                assert_eq!(a[k].to_bits(), b[k].to_bits(), "{a:?} vs {b:?}");
            }
        }
        let names: Vec<&str> = back.layers.iter().map(|l| l.name.as_str()).collect();
        assert_eq!(names, ["channel", "depth", "samples"]);
        assert_eq!(back.layers[0].values, channel);
        assert_eq!(back.layers[1].values, depth);
        assert_eq!(back.layers[2].values, vec![16.0; 6]);
    }

    #[test]
    fn bad_layers_and_files_are_errors() {
        let dir = tempfile::TempDir::new().unwrap();
        let path = dir.path().join("bad.exr");
        let mut im = Image::new(2, 1);
        for (name, len) in [("depth", 3), ("", 2), ("A", 2), ("Δ", 2)] {
            im.layers = vec![Layer {
                name: name.into(),
                values: vec![0.0; len],
            }];
            let e = write_exr(&path, &im).unwrap_err();
            assert!(matches!(e, IoError::ImageLayout { .. }), "{name}: {e}");
            assert!(
                e.to_string().starts_with(&path.display().to_string()),
                "{e}"
            );
        }
        assert!(matches!(read_exr_rgba(&path), Err(IoError::Exr { .. })));
        std::fs::write(&path, b"not an exr").unwrap();
        let e = read_exr_rgba(&path).unwrap_err();
        assert!(e.to_string().contains("bad.exr"), "{e}");

        // An EXR holding only a depth channel is no RGBA image.
        let layer = exr::image::Layer::new(
            (2, 1),
            LayerAttributes::default(),
            Encoding::UNCOMPRESSED,
            AnyChannels::sort(SmallVec::from_vec(vec![AnyChannel::new(
                "Z",
                FlatSamples::F32(vec![1.0, 2.0]),
            )])),
        );
        exr::image::Image::from_layer(layer)
            .write()
            .to_file(&path)
            .unwrap();
        let e = read_exr_rgba(&path).unwrap_err();
        assert!(e.to_string().contains("no R, G and B"), "{e}");
    }
}
