//! Command-line syntax (SPEC section 7).

use clap::{Args, Parser, Subcommand};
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
}

/// The inputs that describe one volume on the command line.
#[derive(Args, Debug, Clone)]
pub struct VolumeArgs {
    /// A volume directory holding `volume.json` (see README), or a manifest file.
    pub scene: Option<PathBuf>,
    /// A raw channel file (repeat for more channels of the same volume).
    #[arg(long = "raw", value_name = "FILE")]
    pub raw: Vec<PathBuf>,
    /// Grid dimensions, overriding the raw file names.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_dims)]
    pub dims: Option<[u32; 3]>,
    /// Voxel type, overriding the raw file names.
    #[arg(long = "type", value_name = "T")]
    pub scalar_type: Option<String>,
    /// Voxel spacing in world units.
    #[arg(long, value_name = "SX,SY,SZ", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub spacing: Option<[f32; 3]>,
    /// Macrocell edge length in voxels.
    #[arg(long, value_name = "N", default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub macrocell: u32,
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    pub volume: VolumeArgs,
    /// Output image (.png or .exr).
    #[arg(
        short = 'o',
        long = "output",
        value_name = "FILE",
        default_value = "out.png"
    )]
    pub output: PathBuf,
    /// Transfer function per --raw channel, in order: a JSON file or a colour map name.
    #[arg(long = "tf", value_name = "FILE")]
    pub tf: Vec<String>,
    /// Image width in pixels.
    #[arg(long, default_value_t = 512, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 512, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub height: u32,
    /// Samples per pixel.
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u32).range(1..))]
    pub spp: u32,
    /// Tracking method: ndda, 1dda, 1dda-clocks, cumulative, blend-max, blend-mix.
    #[arg(long, default_value = "1dda")]
    pub method: String,
    /// Camera: eye, target, up and vertical field of view in degrees.
    #[arg(long, value_name = "EX,EY,EZ,TX,TY,TZ,UX,UY,UZ,FOVY_DEG", value_parser = parse_camera, allow_hyphen_values = true)]
    pub camera: Option<[f32; 10]>,
    /// Background colour.
    #[arg(long, value_name = "R,G,B", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub background: Option<[f32; 3]>,
    /// World units per unit of TF opacity.
    #[arg(
        long = "unit-distance",
        value_name = "D",
        allow_negative_numbers = true
    )]
    pub unit_distance: Option<f32>,
    /// Random seed: same seed, same image.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Render threads (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: Option<u32>,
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
}

#[derive(Args, Debug)]
pub struct InfoArgs {
    #[command(flatten)]
    pub volume: VolumeArgs,
    /// Transfer function per --raw channel (used for majorant statistics).
    #[arg(long = "tf", value_name = "FILE")]
    pub tf: Vec<String>,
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
                eprintln!("error: missing command: render, info or bench (see `mdwt --help`)");
                ExitCode::from(2)
            }
            _ => {
                let text = e.render().to_string();
                let first = text
                    .lines()
                    .find(|l| !l.trim().is_empty())
                    .unwrap_or("error: bad arguments");
                let first = first.trim_start_matches("error: ");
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

fn parse_vec3(s: &str) -> Result<[f32; 3], String> {
    parse_floats::<3>(s)
}

fn parse_camera(s: &str) -> Result<[f32; 10], String> {
    parse_floats::<10>(s)
}

fn parse_dims(s: &str) -> Result<[u32; 3], String> {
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
