//! Command-line syntax (SPEC section 7).

use clap::{Args, Parser, Subcommand};
use mdwt_core::Exposure;
use std::ffi::OsString;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "mdwt",
    version,
    about = "Multi-density Woodcock tracking volume renderer"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render a still (the built-in demo scene when no input is given).
    Render(RenderArgs),
    /// Print volumes, channels, value ranges, grids and their memory.
    Info(InfoArgs),
    /// Run the experiments of BENCHMARKS.md.
    Bench(BenchArgs),
    /// Open an interactive window that refines the picture progressively (press h
    /// in it for the controls).
    View(ViewerArgs),
}

/// The inputs that describe one volume on the command line.
#[derive(Args, Debug, Clone)]
pub struct VolumeArgs {
    /// A glTF scene (.gltf, .glb), a volume directory holding `volume.json` or such a
    /// manifest, or a volume file: raw, NIfTI (.nii, .nii.gz), NRRD (.nrrd, .nhdr), VTK
    /// (.vti, .vtk) or a TIFF stack (.tif, .tiff).
    pub scene: Option<PathBuf>,
    /// More volume files after the first: their channels follow its channels.
    #[arg(value_name = "FILE")]
    pub more: Vec<PathBuf>,
    /// A volume file of any supported format (repeat for more); every array or
    /// component is one channel, in order. `--raw` is the same flag.
    #[arg(long = "volume", visible_alias = "raw", value_name = "FILE")]
    pub volumes: Vec<PathBuf>,
    /// Grid dimensions of raw files, overriding their names.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_dims)]
    pub dims: Option<[u32; 3]>,
    /// Voxel type of raw files, overriding their names.
    #[arg(long = "type", value_name = "T")]
    pub scalar_type: Option<String>,
    /// Voxel spacing in world units (replaces a file's own spacing, with a warning).
    #[arg(long, value_name = "SX,SY,SZ", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub spacing: Option<[f32; 3]>,
    /// Macrocell edge length in voxels, for every volume (over a scene's own
    /// `macrocell_size`); default: the scene's, else chosen per volume (8 for
    /// distributed bricks).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub macrocell: Option<u32>,
}

/// The macrocell size of distributed bricks whose volume sets none and no
/// `--macrocell` is given (single-process renders choose one per volume).
pub const DEFAULT_MACROCELL: u32 = mdwt_setup::DEFAULT_MACROCELL;

/// What to render and how to look at it: shared by `render` and `bench`.
#[derive(Args, Debug, Clone)]
pub struct ViewArgs {
    /// Transfer function per --raw channel, in order: a JSON file or a colour map name.
    #[arg(long = "tf", value_name = "FILE")]
    pub tf: Vec<String>,
    /// Image width in pixels (default 512, or what the height and the scene camera's
    /// aspect ratio give).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub width: Option<u32>,
    /// Image height in pixels (default: the width over the scene camera's aspect
    /// ratio; square without one).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub height: Option<u32>,
    /// Samples per pixel.
    #[arg(long, default_value_t = mdwt_setup::DEFAULT_SPP, value_parser = clap::value_parser!(u32).range(1..))]
    pub spp: u32,
    /// Camera: eye, target, up and vertical field of view in degrees.
    #[arg(long, value_name = "EX,EY,EZ,TX,TY,TZ,UX,UY,UZ,FOVY_DEG", value_parser = parse_camera, allow_hyphen_values = true)]
    pub camera: Option<[f32; 10]>,
    /// Background colour.
    #[arg(long, value_name = "R,G,B", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub background: Option<[f32; 3]>,
    /// Unit distance of every volume, in the volume's own units (overrides the scene).
    #[arg(
        long = "unit-distance",
        value_name = "D",
        allow_negative_numbers = true
    )]
    pub unit_distance: Option<f32>,
    /// Ray-marching step in world units (default: half the smallest voxel spacing).
    #[arg(long, value_name = "D", allow_negative_numbers = true)]
    pub step: Option<f32>,
    /// A directional light: the direction it travels, and its intensity (default 1).
    /// Repeatable; replaces the scene's lights.
    #[arg(long = "light", value_name = "DX,DY,DZ[,E]", value_parser = parse_light, allow_hyphen_values = true)]
    pub lights: Vec<[f32; 4]>,
    /// Exposure of the lights in stops, or `auto` (the brightest light's irradiance at
    /// the scene's centre becomes 1). Default: auto for a glTF scene's own lights,
    /// else 0.
    #[arg(long, value_name = "EV|auto", value_parser = parse_exposure, allow_negative_numbers = true)]
    pub exposure: Option<Exposure>,
    /// Ambient term of the shading with lights (default 0.1).
    #[arg(long, value_name = "A", allow_negative_numbers = true)]
    pub ambient: Option<f32>,
    /// Trace shadow rays (the default whenever there are lights).
    #[arg(long, overrides_with = "no_shadows")]
    pub shadows: bool,
    /// Light without shadow rays (`V = 1`).
    #[arg(long = "no-shadows", overrides_with = "shadows")]
    pub no_shadows: bool,
    /// Transmittance estimator of shadow rays: delta or ratio.
    #[arg(long = "shadow-estimator", value_name = "E")]
    pub shadow_estimator: Option<String>,
    /// Blinn–Phong shading on the normal −∇α of the collided channel.
    #[arg(long = "gradient-shading")]
    pub gradient_shading: bool,
    /// Random seed: same seed, same image.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Render threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: Option<u32>,
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    pub volume: VolumeArgs,
    #[command(flatten)]
    pub view: ViewArgs,
    /// Output image (.png or .exr).
    #[arg(
        short = 'o',
        long = "output",
        value_name = "FILE",
        default_value = "out.png"
    )]
    pub output: PathBuf,
    /// Method: ndda, 1dda, 1dda-clocks, cumulative, blend-max, blend-mix, rm-density, rm-max, rm-mix.
    #[arg(long, default_value = "1dda")]
    pub method: String,
    /// Extra layer: depth, channel or samples (repeatable). EXR output holds them as
    /// layers; PNG output gets one false-colour PNG per layer beside it.
    #[arg(long = "aov", value_name = "NAME")]
    pub aov: Vec<String>,
    /// Stop after this many seconds (at least one sample per pixel is taken).
    #[arg(
        long = "time-limit",
        value_name = "SECONDS",
        allow_negative_numbers = true
    )]
    pub time_limit: Option<f64>,
    /// Write render statistics as JSON.
    #[arg(long, value_name = "FILE.json")]
    pub stats: Option<PathBuf>,
    /// Write RGB PNGs without the alpha channel.
    #[arg(long = "no-alpha")]
    pub no_alpha: bool,
    /// No progress bar, no summary line.
    #[arg(long, short)]
    pub quiet: bool,
    /// Progress on stderr: auto (a bar on a terminal, plain lines otherwise), bar,
    /// plain (a line every few seconds with spp done, rate and ETA) or none.
    #[arg(long, value_name = "MODE", default_value = "auto")]
    pub progress: String,
    /// Under `mpirun` (an mdwt built with `--features mpi`, SPEC section 9): split the
    /// render over the ranks by `samples` (every rank holds the scene and renders a
    /// share of each pixel's samples; the default) or `bricks` (every rank holds one
    /// brick of each volume).
    #[arg(long, value_name = "samples|bricks")]
    pub distribute: Option<String>,
}

/// `mdwt view`: what `render` takes, but for the output files.
#[derive(Args, Debug)]
// The viewer keeps refining to far more samples than a still's default takes.
#[command(mut_arg("spp", |a| a
    .default_value("1024")
    .help("Samples per pixel at which refinement pauses (until the view changes)")))]
pub struct ViewerArgs {
    #[command(flatten)]
    pub volume: VolumeArgs,
    #[command(flatten)]
    pub view: ViewArgs,
    /// Method at start (m cycles them): ndda, 1dda, 1dda-clocks, cumulative, blend-max, blend-mix, rm-density, rm-max, rm-mix.
    #[arg(long, default_value = "1dda")]
    pub method: String,
    /// The time each progressive pass aims at, in milliseconds: the viewer takes as
    /// many samples per pass as fit.
    #[arg(long = "pass-ms", value_name = "MS", default_value_t = 30, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    pub pass_ms: u32,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// The experiment: methods (speed of every method), quality (error versus time,
    /// the paper's Figures 4–6 and Table 2), shadows (delta versus ratio tracking).
    pub experiment: String,
    #[command(flatten)]
    pub volume: VolumeArgs,
    #[command(flatten)]
    pub view: ViewArgs,
    /// Methods to time (comma-separated; default: all).
    #[arg(long, value_name = "M,M,...")]
    pub methods: Option<String>,
    /// Timed repetitions per configuration; the fastest is reported.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub repeat: u32,
    /// Directory for CSV files, plots and images.
    #[arg(long = "out", value_name = "DIR", default_value = "bench-out")]
    pub out: PathBuf,
    /// The brain example directory (quality and shadows experiments).
    #[arg(long, value_name = "DIR", default_value = "examples/brain")]
    pub brain: PathBuf,
}

#[derive(Args, Debug)]
pub struct InfoArgs {
    #[command(flatten)]
    pub volume: VolumeArgs,
    /// Transfer function per channel (used for majorant statistics).
    #[arg(long = "tf", value_name = "FILE")]
    pub tf: Vec<String>,
    /// Print the report as one JSON document (for scripts and batch jobs).
    #[arg(long)]
    pub json: bool,
    /// With `bricks`: the brick layout `mdwt render --distribute bricks` would use
    /// over `--ranks` processes, and the memory each would hold (no MPI needed).
    #[arg(long, value_name = "bricks", requires = "ranks")]
    pub distribute: Option<String>,
    /// Processes of the `--distribute` layout.
    #[arg(long, value_name = "P", value_parser = clap::value_parser!(u32).range(1..=1_000_000), requires = "distribute")]
    pub ranks: Option<u32>,
    /// The layout with the two-voxel apron gradient shading needs (as `render
    /// --gradient-shading` reads it).
    #[arg(long = "gradient-shading", requires = "distribute")]
    pub gradient_shading: bool,
}

/// Parses `args`; on failure prints clap's first line (SPEC: one `error:` line) and
/// returns the exit code: 0 for --help and --version, 2 otherwise.
pub fn parse<I, T>(args: I) -> Result<Cli, ExitCode>
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    Cli::try_parse_from(args).map_err(|e| {
        use clap::error::ErrorKind;
        match e.kind() {
            ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
                let _ = e.print();
                ExitCode::SUCCESS
            }
            ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
                eprintln!(
                    "error: missing command: render, view, info or bench (see `mdwt --help`)"
                );
                ExitCode::from(2)
            }
            _ => {
                let text = e.render().to_string();
                let mut lines = text.lines().skip_while(|l| l.trim().is_empty());
                let mut first = lines
                    .next()
                    .unwrap_or("error: bad arguments")
                    .trim_start_matches("error: ")
                    .to_string();
                // "the following required arguments were not provided:" lists them on
                // the indented lines below: they belong in the one line.
                if first.ends_with(':') {
                    let listed: Vec<&str> = lines
                        .take_while(|l| l.starts_with(' ') && !l.trim().is_empty())
                        .map(str::trim)
                        .collect();
                    first = format!("{first} {}", listed.join(", "));
                }
                eprintln!("error: {first} (see `mdwt --help`)");
                ExitCode::from(2)
            }
        }
    })
}

fn parse_floats<const N: usize>(s: &str) -> Result<[f32; N], String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f32>()
                .map_err(|_| format!("`{x}` is not a number"))
        })
        .collect::<Result<_, _>>()?;
    if v.iter().any(|x| !x.is_finite()) {
        return Err("values must be finite".into());
    }
    v.try_into()
        .map_err(|v: Vec<f32>| format!("expected {N} comma-separated numbers, got {}", v.len()))
}

/// `X,Y,Z` (`--eye`, `--spacing`, …): three finite numbers.
pub fn parse_vec3(s: &str) -> Result<[f32; 3], String> {
    parse_floats::<3>(s)
}

/// `--light DX,DY,DZ[,E]`: a direction and an optional intensity (default 1).
pub fn parse_light(s: &str) -> Result<[f32; 4], String> {
    let n = s.split(',').count();
    match n {
        3 => {
            let [x, y, z] = parse_floats::<3>(s)?;
            Ok([x, y, z, 1.0])
        }
        4 => parse_floats::<4>(s),
        _ => Err(format!("expected DX,DY,DZ or DX,DY,DZ,E, got {n} numbers")),
    }
}

/// `--exposure auto|EV`.
pub fn parse_exposure(s: &str) -> Result<Exposure, String> {
    Exposure::parse(s).map_err(|e| e.to_string())
}

/// `--camera`: eye, target, up and vertical field of view, ten finite numbers.
pub fn parse_camera(s: &str) -> Result<[f32; 10], String> {
    parse_floats::<10>(s)
}

/// `--dims X,Y,Z`: three whole numbers.
pub fn parse_dims(s: &str) -> Result<[u32; 3], String> {
    let v: Vec<u32> = s
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<u32>()
                .map_err(|_| format!("`{x}` is not a whole number"))
        })
        .collect::<Result<_, _>>()?;
    v.try_into()
        .map_err(|v: Vec<u32>| format!("expected 3 comma-separated dimensions, got {}", v.len()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn join(v: &[f32]) -> String {
        v.iter().map(f32::to_string).collect::<Vec<_>>().join(", ")
    }

    #[test]
    fn values_parse_or_explain() {
        assert_eq!(parse_vec3(" 1, -2.5,3e2"), Ok([1.0, -2.5, 300.0]));
        assert_eq!(parse_light("0,-1,0"), Ok([0.0, -1.0, 0.0, 1.0]));
        assert_eq!(parse_dims("99,117,95"), Ok([99, 117, 95]));
        assert_eq!(parse_exposure("auto"), Ok(Exposure::Auto));
        for (got, needle) in [
            (parse_vec3("1,2").unwrap_err(), "got 2"),
            (parse_vec3("1,x,2").unwrap_err(), "`x` is not a number"),
            (parse_vec3("1,inf,2").unwrap_err(), "finite"),
            (parse_light("1,2,3,4,5").unwrap_err(), "got 5 numbers"),
            (parse_camera("").unwrap_err(), "not a number"),
            (parse_dims("1,2,-3").unwrap_err(), "not a whole number"),
            (parse_exposure("1e3").unwrap_err(), "within"),
        ] {
            assert!(got.contains(needle), "{got}");
        }
    }

    proptest! {
        /// Finite numbers printed as flags read back exactly; any other text is an
        /// error, never a panic or a non-finite value.
        #[test]
        fn values_round_trip(v in proptest::array::uniform10(any::<f32>()
            .prop_filter("finite", |x| x.is_finite())), d in any::<[u32; 3]>()) {
            prop_assert_eq!(parse_camera(&join(&v)), Ok(v));
            prop_assert_eq!(parse_vec3(&join(&v[..3])), Ok([v[0], v[1], v[2]]));
            prop_assert_eq!(parse_light(&join(&v[..4])), Ok([v[0], v[1], v[2], v[3]]));
            prop_assert_eq!(parse_dims(&format!("{},{} ,{}", d[0], d[1], d[2])), Ok(d));
        }

        #[test]
        fn any_text_is_a_value_or_an_error(s in "\\PC{0,40}") {
            for v in [parse_vec3(&s).map(|v| v.to_vec()), parse_light(&s).map(|v| v.to_vec()),
                      parse_camera(&s).map(|v| v.to_vec())].into_iter().flatten() {
                prop_assert!(v.iter().all(|x| x.is_finite()));
            }
            let _ = parse_dims(&s);
            if let Ok(e) = parse_exposure(&s) {
                prop_assert!(e.validate().is_ok());
            }
        }
    }
}
