//! `mdwt bench`: runs the experiments of BENCHMARKS.md. This module only turns the
//! arguments into scenes and settings; `mdwt_bench` measures, writes the CSV files,
//! plots and images, and formats the tables printed here.

use crate::CliError;
use crate::args::BenchArgs;
use crate::setup;
use mdwt_core::Scene;
use mdwt_integrator::Method;

pub fn run(a: BenchArgs) -> Result<(), CliError> {
    let text = match a.experiment.as_str() {
        "methods" => methods(&a)?,
        "shadows" => {
            let settings = setup::settings(&a.volume, &a.view, Method::OneDda)?;
            mdwt_bench::shadows(scenes(&a)?, &settings, a.repeat, &a.out)?
        }
        "quality" => {
            let settings = setup::settings(&a.volume, &a.view, Method::OneDda)?;
            let mut progress = |line: &str| eprintln!("{line}");
            mdwt_bench::quality(&scenes(&a)?, &settings, a.repeat, &a.out, &mut progress)?
        }
        other => {
            return Err(CliError(format!(
                "bench: unknown experiment `{other}` (accepted: methods, quality, shadows)"
            )));
        }
    };
    crate::print_stdout(&text);
    Ok(())
}

fn method_list(a: &BenchArgs, default: &[Method]) -> Result<Vec<Method>, CliError> {
    match &a.methods {
        None => Ok(default.to_vec()),
        Some(list) => list.split(',').map(|m| setup::method(m.trim())).collect(),
    }
}

/// Speed of each method on the scene of the volume arguments.
fn methods(a: &BenchArgs) -> Result<String, CliError> {
    let input = setup::scene(&a.volume, &a.view)?;
    let settings = setup::settings(&a.volume, &a.view, Method::OneDda)?;
    let list = method_list(a, &Method::ALL)?;
    Ok(mdwt_bench::methods(
        &input.label,
        &input.scene,
        &settings,
        &list,
        a.repeat,
        &a.out,
    )?)
}

/// The brain camera of the README.
const BRAIN_CAMERA: [f32; 10] = [-260.0, 300.0, 230.0, 99.0, 117.0, 95.0, 0.0, 0.0, 1.0, 30.0];

/// The two scenes of the quality and shadows experiments: the demo and the brain
/// example (with the README's camera unless `--camera` is given).
fn scenes(a: &BenchArgs) -> Result<Vec<(String, Scene)>, CliError> {
    let mut demo_args = a.volume.clone();
    demo_args.scene = None;
    demo_args.volumes.clear();
    let demo = setup::scene(&demo_args, &a.view)?.scene;
    let mut brain_args = a.volume.clone();
    brain_args.scene = Some(a.brain.clone());
    brain_args.volumes.clear();
    let mut view = a.view.clone();
    view.camera = view.camera.or(Some(BRAIN_CAMERA));
    let brain = setup::scene(&brain_args, &view)?.scene;
    Ok(vec![("demo".into(), demo), ("brain".into(), brain)])
}
