//! The options of `mdwt render` as data, how messages name them, and the parsers of
//! the options that front ends receive as names.

use crate::SetupError;
use glam::{UVec3, Vec3};
use mdwt_core::{Camera, Exposure, Light, ScalarType, TransferFunction};
use mdwt_integrator::{Aovs, Method, RenderSettings, ShadowEstimator};

/// How messages name an option: as the command line writes it (`--unit-distance`) or as
/// keyword arguments and C struct fields do (`unit_distance`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Naming {
    /// `--spacing`, `--tf`, `--type`: the `mdwt` command.
    #[default]
    Flags,
    /// `spacing`, `tfs`, `dtype`: Python keyword arguments.
    Keywords,
    /// `spacing`, `tfs`, `scalar_type`: the fields of the C library's structs.
    Fields,
}

impl Naming {
    /// The name of the option whose command-line flag is `--{flag}`.
    pub fn option(self, flag: &str) -> String {
        match self {
            Naming::Flags => format!("--{flag}"),
            Naming::Keywords | Naming::Fields => match flag {
                "type" if self == Naming::Keywords => "dtype".into(),
                "type" => "scalar_type".into(),
                "tf" => "tfs".into(),
                "light" => "lights".into(),
                "aov" => "aovs".into(),
                other => other.replace('-', "_"),
            },
        }
    }

    /// What the volume files are called in messages.
    pub(crate) fn files(self) -> &'static str {
        match self {
            Naming::Flags => "volume files (--volume, --raw)",
            Naming::Keywords | Naming::Fields => "volume files",
        }
    }

    /// The volume files as one group, in messages about their channels.
    pub(crate) fn the_files(self) -> &'static str {
        match self {
            Naming::Flags => "the --volume/--raw files",
            Naming::Keywords | Naming::Fields => "the volume files",
        }
    }
}

/// One channel's transfer function, as a front end receives it.
#[derive(Clone, Debug, PartialEq)]
pub enum TfSpec {
    /// A TF file (native JSON or a ParaView export) if one of that name exists, else a
    /// built-in colour-map name (`viridis`, …): what `--tf` takes.
    Arg(String),
    /// TF JSON text (a native TF object or a ParaView export), as a binding receives a
    /// dictionary or a C string.
    Json(String),
    /// A transfer function already built.
    Tf(TransferFunction),
}

/// Everything a front end may ask of a render besides its source: the flags of
/// `mdwt render` (SPEC section 7) as data. [`Default`] is what the command does without
/// flags.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// How messages name the options.
    pub naming: Naming,
    /// Grid dimensions of raw files, over their names (`--dims`).
    pub dims: Option<UVec3>,
    /// Voxel type of raw files, over their names (`--type`).
    pub scalar_type: Option<ScalarType>,
    /// Voxel spacing, over the files' own (`--spacing`).
    pub spacing: Option<Vec3>,
    /// Macrocell edge in voxels for every volume, over a scene's own (`--macrocell`);
    /// default: the scene's, else the renderer chooses one per volume
    /// (`mdwt_integrator::VolumeMedium::chosen_cells`; [`DEFAULT_MACROCELL`] for
    /// distributed bricks).
    pub macrocell: Option<u32>,
    /// Transfer functions paired with the channels in order (`--tf`); channels past
    /// the end get the built-in map of their index.
    pub tfs: Vec<TfSpec>,
    /// The camera, over the scene's (`--camera`).
    pub camera: Option<Camera>,
    /// Lights replacing the scene's (`--light`); lights given so are not auto-exposed.
    pub lights: Vec<Light>,
    /// Image width (`--width`); default: [`image_size`](mdwt_core::camera::image_size).
    pub width: Option<u32>,
    /// Image height (`--height`); default from the width and the camera's aspect.
    pub height: Option<u32>,
    /// Samples per pixel (`--spp`).
    pub spp: u32,
    /// The method (`--method`).
    pub method: Method,
    /// The seed (`--seed`).
    pub seed: u64,
    /// Background colour, over the scene's (`--background`).
    pub background: Option<Vec3>,
    /// Unit distance of every volume, over the scene's (`--unit-distance`).
    pub unit_distance: Option<f32>,
    /// Ray-marching step in world units (`--step`).
    pub step: Option<f32>,
    /// Exposure of the lights (`--exposure`).
    pub exposure: Option<Exposure>,
    /// Ambient term with lights (`--ambient`).
    pub ambient: Option<f32>,
    /// Shadow rays (`--no-shadows` turns them off).
    pub shadows: bool,
    /// Transmittance estimator of shadow rays (`--shadow-estimator`).
    pub shadow_estimator: ShadowEstimator,
    /// Blinn–Phong shading (`--gradient-shading`).
    pub gradient_shading: bool,
    /// Render threads (`--threads`); `None`: every core.
    pub threads: Option<usize>,
    /// Extra layers to accumulate (`--aov`).
    pub aovs: Aovs,
}

/// The macrocell size of distributed bricks (which are cut along macrocells before any
/// medium exists to choose one) when neither the volume nor an option sets one.
pub const DEFAULT_MACROCELL: u32 = 8;

/// Samples per pixel when none are asked for.
pub const DEFAULT_SPP: u32 = 16;

impl Default for Options {
    fn default() -> Self {
        let s = RenderSettings::default();
        Self {
            naming: Naming::Flags,
            dims: None,
            scalar_type: None,
            spacing: None,
            macrocell: None,
            tfs: Vec::new(),
            camera: None,
            lights: Vec::new(),
            width: None,
            height: None,
            spp: DEFAULT_SPP,
            method: s.method,
            seed: s.seed,
            background: None,
            unit_distance: None,
            step: None,
            exposure: None,
            ambient: None,
            shadows: s.shadows,
            shadow_estimator: ShadowEstimator::DEFAULT,
            gradient_shading: false,
            threads: None,
            aovs: Aovs::default(),
        }
    }
}

impl Options {
    /// The defaults, with messages naming options as `naming` says.
    pub fn with_naming(naming: Naming) -> Self {
        Self {
            naming,
            ..Self::default()
        }
    }

    /// An error about option `flag` (see [`Naming::option`]).
    pub(crate) fn error(&self, flag: &str, problem: impl std::fmt::Display) -> SetupError {
        SetupError::Usage(format!("{}: {problem}", self.naming.option(flag)))
    }
}

/// Parses a method name (`--method`).
pub fn parse_method(name: &str, naming: Naming) -> Result<Method, SetupError> {
    Method::parse(name).ok_or_else(|| {
        let names: Vec<_> = Method::ALL.iter().map(|m| m.name()).collect();
        SetupError::Usage(format!(
            "{}: unknown method `{name}` (accepted: {})",
            naming.option("method"),
            names.join(", ")
        ))
    })
}

/// Parses a shadow-estimator name (`--shadow-estimator`).
pub fn parse_shadow_estimator(name: &str, naming: Naming) -> Result<ShadowEstimator, SetupError> {
    ShadowEstimator::parse(name).ok_or_else(|| {
        SetupError::Usage(format!(
            "{}: unknown estimator `{name}` (accepted: delta, ratio)",
            naming.option("shadow-estimator")
        ))
    })
}

/// Parses a voxel type name of SPEC section 1 (`--type`).
pub fn parse_scalar_type(name: &str, naming: Naming) -> Result<ScalarType, SetupError> {
    ScalarType::parse(name).ok_or_else(|| {
        let names: Vec<_> = ScalarType::ALL.iter().map(|t| t.name()).collect();
        SetupError::Usage(format!(
            "{}: unknown voxel type `{name}` (accepted: {})",
            naming.option("type"),
            names.join(", ")
        ))
    })
}

/// Parses the names of extra layers (`--aov`): `depth`, `channel`, `samples`.
pub fn parse_aovs<S: AsRef<str>>(names: &[S], naming: Naming) -> Result<Aovs, SetupError> {
    let mut a = Aovs::default();
    for n in names {
        match n.as_ref() {
            "depth" => a.depth = true,
            "channel" => a.channel = true,
            "samples" => a.samples = true,
            other => {
                return Err(SetupError::Usage(format!(
                    "{}: unknown layer `{other}` (accepted: depth, channel, samples)",
                    naming.option("aov")
                )));
            }
        }
    }
    Ok(a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_the_caller() {
        assert_eq!(Naming::Flags.option("unit-distance"), "--unit-distance");
        assert_eq!(Naming::Keywords.option("unit-distance"), "unit_distance");
        assert_eq!(Naming::Keywords.option("type"), "dtype");
        assert_eq!(Naming::Keywords.option("tf"), "tfs");
        assert_eq!(Naming::Fields.option("type"), "scalar_type");
        assert_eq!(Naming::Fields.option("light"), "lights");
        let e = parse_method("fast", Naming::Keywords)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("method: unknown method `fast`"), "{e}");
        let e = parse_scalar_type("float16", Naming::Flags)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("--type: unknown voxel type") && e.contains("uint8"));
        assert!(parse_shadow_estimator("ratio", Naming::Flags).is_ok());
        assert!(parse_aovs(&["depth", "nope"], Naming::Keywords).is_err());
    }

    #[test]
    fn defaults_are_the_commands() {
        let o = Options::default();
        let s = RenderSettings::default();
        assert_eq!(
            (o.spp, o.method, o.seed, o.shadows),
            (16, s.method, 0, true)
        );
    }
}
