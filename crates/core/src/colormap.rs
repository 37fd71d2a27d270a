//! Built-in colour maps, the default transfer functions of channels without one.
//!
//! Each map is a short list of control points sampled from the published map; the
//! renderer interpolates them linearly like any user TF.

use crate::tf::TransferFunction;

/// Names of the built-in maps, in the order channels without a TF receive them: the
/// first few differ most in hue, so that a multi-channel render stays legible.
pub const NAMES: [&str; 7] = [
    "viridis",
    "magma",
    "coolwarm",
    "plasma",
    "cividis",
    "inferno",
    "grayscale",
];

const VIRIDIS: [[f32; 3]; 9] = [
    [0.267, 0.005, 0.329],
    [0.283, 0.141, 0.458],
    [0.254, 0.265, 0.530],
    [0.207, 0.372, 0.553],
    [0.164, 0.471, 0.558],
    [0.128, 0.567, 0.551],
    [0.135, 0.659, 0.518],
    [0.369, 0.789, 0.383],
    [0.993, 0.906, 0.144],
];
const MAGMA: [[f32; 3]; 9] = [
    [0.001, 0.000, 0.014],
    [0.113, 0.065, 0.277],
    [0.317, 0.072, 0.485],
    [0.513, 0.148, 0.508],
    [0.716, 0.215, 0.475],
    [0.907, 0.310, 0.388],
    [0.987, 0.536, 0.382],
    [0.996, 0.772, 0.534],
    [0.987, 0.991, 0.750],
];
const INFERNO: [[f32; 3]; 9] = [
    [0.001, 0.000, 0.014],
    [0.128, 0.047, 0.298],
    [0.341, 0.062, 0.429],
    [0.550, 0.161, 0.406],
    [0.735, 0.216, 0.330],
    [0.890, 0.346, 0.200],
    [0.978, 0.557, 0.035],
    [0.976, 0.790, 0.178],
    [0.988, 0.998, 0.645],
];
const PLASMA: [[f32; 3]; 9] = [
    [0.050, 0.030, 0.528],
    [0.254, 0.014, 0.615],
    [0.417, 0.001, 0.658],
    [0.562, 0.051, 0.642],
    [0.692, 0.165, 0.565],
    [0.798, 0.280, 0.470],
    [0.881, 0.393, 0.383],
    [0.949, 0.517, 0.295],
    [0.940, 0.975, 0.131],
];
const CIVIDIS: [[f32; 3]; 5] = [
    [0.000, 0.135, 0.304],
    [0.267, 0.305, 0.427],
    [0.487, 0.482, 0.471],
    [0.738, 0.672, 0.430],
    [0.995, 0.907, 0.217],
];
const COOLWARM: [[f32; 3]; 5] = [
    [0.230, 0.299, 0.754],
    [0.552, 0.690, 0.996],
    [0.865, 0.865, 0.865],
    [0.958, 0.604, 0.482],
    [0.706, 0.016, 0.150],
];
const GRAYSCALE: [[f32; 3]; 2] = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]];

/// Colour control points `[x, r, g, b]` of a built-in map, `None` for an unknown name.
pub fn color_points(name: &str) -> Option<Vec<[f32; 4]>> {
    let table: &[[f32; 3]] = match name {
        "viridis" => &VIRIDIS,
        "magma" => &MAGMA,
        "inferno" => &INFERNO,
        "plasma" => &PLASMA,
        "cividis" => &CIVIDIS,
        "coolwarm" => &COOLWARM,
        "grayscale" | "greyscale" | "gray" | "grey" => &GRAYSCALE,
        _ => return None,
    };
    let last = (table.len() - 1) as f32;
    Some(
        table
            .iter()
            .enumerate()
            .map(|(i, c)| [i as f32 / last, c[0], c[1], c[2]])
            .collect(),
    )
}

/// The TF of a built-in map: its colours with a linear opacity ramp from 0 to 1 over
/// the channel's value range.
pub fn transfer_function(name: &str) -> Option<TransferFunction> {
    let mut tf = TransferFunction::new(color_points(name)?, vec![[0.0, 0.0], [1.0, 1.0]]);
    tf.name = Some(name.to_string());
    Some(tf)
}

/// The default TF of channel `index` of a volume: distinct maps for distinct channels.
pub fn default_for_channel(index: usize) -> TransferFunction {
    transfer_function(NAMES[index % NAMES.len()]).expect("built-in map")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_named_map_is_a_valid_tf() {
        for n in NAMES {
            transfer_function(n).unwrap().validate().unwrap();
        }
        assert!(transfer_function("jet").is_none());
    }
}
