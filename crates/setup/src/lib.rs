//! `mdwt-setup` sits just below mdwt's front ends (the `mdwt` command, the Python
//! package, the C library), above `mdwt-io` and `mdwt-integrator`: it holds what they
//! share, so that the same source, options and seed give the same pixels whichever of
//! them renders.
//!
//! - [`Options`]: the flags of `mdwt render` (SPEC section 7) as data, with the
//!   command's defaults; [`Naming`] says how messages name them (`--unit-distance` or
//!   `unit_distance`), and the `parse_…` functions read the options given as names.
//! - [`Source`] and [`load`]: a glTF scene, a manifest, volume files of any format,
//!   channels in memory or the demo, loaded into a [`Scene`](mdwt_core::Scene) with one
//!   transfer function per channel (defaults filled in), the macrocell sizes set, the
//!   camera and lights of the options applied, and the warnings to show ([`Input`]).
//! - [`settings_for`]: the [`RenderSettings`](mdwt_integrator::RenderSettings) of the
//!   options for a loaded scene, the image size completed from its camera's aspect.
//!
//! ```no_run
//! use mdwt_setup::{Naming, Options, Source};
//! let mut options = Options::with_naming(Naming::Keywords);
//! options.spp = 4;
//! let source = Source::from_paths(vec!["brain.nii.gz".into()], options.naming)?;
//! let input = mdwt_setup::load(&source, &options)?;
//! let settings = mdwt_setup::settings_for(&options, &input.scene);
//! let mut renderer = mdwt_integrator::Renderer::new(&input.scene, settings)?;
//! renderer.render();
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

mod error;
mod load;
mod options;
mod settings;

pub use error::SetupError;
pub use load::{
    Input, Source, apply_view, check_raw_dims, check_view, finish, is_gltf, is_manifest, load,
    load_scene, raw_options, read_files, resolve_tf, scene_from_files,
};
pub use options::{
    DEFAULT_MACROCELL, DEFAULT_SPP, Naming, Options, TfSpec, parse_aovs, parse_method,
    parse_scalar_type, parse_shadow_estimator,
};
pub use settings::{image_size, settings, settings_for};
