//! Render settings and the method table of SPEC section 4.

use crate::trackers::Tracker;
use glam::Vec3;
use mdwt_core::Exposure;

/// A rendering method (`--method`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    /// Method #1: one DDA per channel, nearest real collision wins.
    Ndda,
    /// Method #2 ("syncDDA"): one DDA, channels tracked in turn inside each cell.
    OneDda,
    /// Method #2 with N exponential clocks in flight, advancing the nearest.
    OneDdaClocks,
    /// Method #3: one DDA over the summed majorant, channel picked at the collision.
    Cumulative,
    /// Woodcock tracking of the max-opacity blend.
    BlendMax,
    /// Woodcock tracking of the mix blend.
    BlendMix,
    /// Ray marching of the density blend.
    RmDensity,
    /// Ray marching of the max-opacity blend.
    RmMax,
    /// Ray marching of the mix blend.
    RmMix,
}

/// How shadow rays estimate the transmittance `V_l` to a light (`--shadow-estimator`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ShadowEstimator {
    /// One delta-tracking walk: 0 or 1 (the paper's choice).
    Delta,
    /// Ratio tracking over the same majorants, with Russian roulette.
    Ratio,
}

impl ShadowEstimator {
    /// The default, chosen by measured efficiency (BENCHMARKS.md).
    pub const DEFAULT: ShadowEstimator = ShadowEstimator::Ratio;

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            ShadowEstimator::Delta => "delta",
            ShadowEstimator::Ratio => "ratio",
        }
    }

    /// Parses a command-line name.
    pub fn parse(name: &str) -> Option<Self> {
        [ShadowEstimator::Delta, ShadowEstimator::Ratio]
            .into_iter()
            .find(|e| e.name() == name)
    }
}

/// How overlapping channels (and instances) combine into one medium (SPEC section 4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Blend {
    /// The physical model: extinctions add, colours weigh by extinction.
    Density,
    /// `σ = max_m σ_m`, the colour of the densest channel.
    Max,
    /// `σ = max_m σ_m`, colour `Σ σ_m c_m / max_m σ_m`.
    Mix,
}

impl Method {
    /// Every method, in SPEC order.
    pub const ALL: [Method; 9] = [
        Method::Ndda,
        Method::OneDda,
        Method::OneDdaClocks,
        Method::Cumulative,
        Method::BlendMax,
        Method::BlendMix,
        Method::RmDensity,
        Method::RmMax,
        Method::RmMix,
    ];

    /// The Monte Carlo (Woodcock) methods: unbiased for their blend.
    pub const TRACKERS: [Method; 6] = [
        Method::Ndda,
        Method::OneDda,
        Method::OneDdaClocks,
        Method::Cumulative,
        Method::BlendMax,
        Method::BlendMix,
    ];

    /// The methods that estimate the density blend by Woodcock tracking.
    pub const DENSITY: [Method; 4] = [
        Method::Ndda,
        Method::OneDda,
        Method::OneDdaClocks,
        Method::Cumulative,
    ];

    /// The ray marchers.
    pub const MARCHERS: [Method; 3] = [Method::RmDensity, Method::RmMax, Method::RmMix];

    /// The blend this method estimates.
    pub fn blend(self) -> Blend {
        match self {
            Method::BlendMax | Method::RmMax => Blend::Max,
            Method::BlendMix | Method::RmMix => Blend::Mix,
            _ => Blend::Density,
        }
    }

    /// Whether this is a ray marcher (deterministic given its jitter, biased by its
    /// step) rather than a Woodcock tracker.
    pub fn is_marcher(self) -> bool {
        Method::MARCHERS.contains(&self)
    }

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Method::Ndda => "ndda",
            Method::OneDda => "1dda",
            Method::OneDdaClocks => "1dda-clocks",
            Method::Cumulative => "cumulative",
            Method::BlendMax => "blend-max",
            Method::BlendMix => "blend-mix",
            Method::RmDensity => "rm-density",
            Method::RmMax => "rm-max",
            Method::RmMix => "rm-mix",
        }
    }

    /// Parses a command-line name.
    pub fn parse(name: &str) -> Option<Method> {
        Method::ALL.into_iter().find(|m| m.name() == name)
    }

    /// How this method finds its picture: a tracker, or the ray marcher (whose blend
    /// is [`Method::blend`]).
    pub(crate) fn technique(self) -> Technique {
        Technique::Track(match self {
            Method::Ndda => Tracker::Ndda,
            Method::OneDda => Tracker::OneDda,
            Method::OneDdaClocks => Tracker::OneDdaClocks,
            Method::Cumulative => Tracker::Cumulative,
            Method::BlendMax => Tracker::BlendMax,
            Method::BlendMix => Tracker::BlendMix,
            Method::RmDensity | Method::RmMax | Method::RmMix => return Technique::March,
        })
    }
}

/// The two kinds of method: Woodcock tracking to the first real collision, or ray
/// marching that composites whole rays.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Technique {
    /// A Monte Carlo tracker.
    Track(Tracker),
    /// The ray marcher.
    March,
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Everything about a render that is not the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Samples per pixel that [`Renderer::render`](crate::Renderer::render) takes.
    pub spp: u32,
    /// The tracking method.
    pub method: Method,
    /// Seed of every random decision: same seed, same bytes.
    pub seed: u64,
    /// Macrocell edge in voxels, for instances that do not set their own; `None`
    /// chooses one per volume ([`VolumeMedium::chosen_cells`](crate::VolumeMedium::chosen_cells)).
    pub macrocell_size: Option<u32>,
    /// Background colour; `None` uses the scene's, else black.
    pub background: Option<Vec3>,
    /// World units per unit of TF opacity; `None` uses the scene's, else 1.
    pub unit_distance: Option<f32>,
    /// Render threads; `None` uses every core.
    pub threads: Option<usize>,
    /// Jitter sample positions over the pixel (SPEC section 5); off samples centres.
    pub jitter: bool,
    /// Ray-marching step in world units; `None` is half the smallest voxel spacing in
    /// world units over all instances (the Nyquist rate).
    pub step: Option<f32>,
    /// Ray marchers stop once the accumulated alpha reaches this (SPEC: 0.99);
    /// 1 or more disables early termination.
    pub early_termination: f32,
    /// Trace shadow rays to the scene's lights (with lights only).
    pub shadows: bool,
    /// The estimator of `V_l`.
    pub shadow_estimator: ShadowEstimator,
    /// Blinn–Phong on the normal `−∇α` of the collided channel instead of `g = 1`.
    pub gradient_shading: bool,
    /// Ambient term with lights; `None` uses the scene's, else 0.1.
    pub ambient: Option<f32>,
    /// Exposure of the lights (SPEC section 3); `None` uses the scene's, else 0 EV.
    pub exposure: Option<Exposure>,
    /// Extra image layers to accumulate.
    pub aovs: Aovs,
}

/// Extra per-pixel layers (`--aov`), written into EXR files beside RGBA.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Aovs {
    /// Mean distance to the first collision.
    pub depth: bool,
    /// The channel most samples collided with.
    pub channel: bool,
    /// Density evaluations per camera sample: where the tracker spends its time.
    pub samples: bool,
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            width: 512,
            height: 512,
            spp: 16,
            method: Method::OneDda,
            seed: 0,
            macrocell_size: None,
            background: None,
            unit_distance: None,
            threads: None,
            jitter: true,
            step: None,
            early_termination: 0.99,
            shadows: true,
            shadow_estimator: ShadowEstimator::DEFAULT,
            gradient_shading: false,
            ambient: None,
            exposure: None,
            aovs: Aovs::default(),
        }
    }
}

impl RenderSettings {
    /// Checks ranges a user can get wrong.
    pub fn validate(&self) -> Result<(), SettingsError> {
        let (width, height) = (self.width, self.height);
        if width == 0 || height == 0 {
            return Err(SettingsError::EmptyImage { width, height });
        }
        // Accumulation keeps 64 bytes per pixel: 2^26 pixels (8192²) is 4 GiB.
        if (width as u64) * (height as u64) > (1 << 26) {
            return Err(SettingsError::ImageTooLarge { width, height });
        }
        if self.macrocell_size == Some(0) {
            return Err(SettingsError::ZeroMacrocell);
        }
        if let Some(d) = self.unit_distance.filter(|d| !(d.is_finite() && *d > 0.0)) {
            return Err(SettingsError::UnitDistance(d));
        }
        if self.background.is_some_and(|b| !b.is_finite()) {
            return Err(SettingsError::Background);
        }
        if let Some(d) = self.step.filter(|d| !(d.is_finite() && *d > 0.0)) {
            return Err(SettingsError::Step(d));
        }
        if self.early_termination.is_nan() || self.early_termination <= 0.0 {
            return Err(SettingsError::EarlyTermination(self.early_termination));
        }
        if let Some(a) = self.ambient.filter(|a| !(a.is_finite() && *a >= 0.0)) {
            return Err(SettingsError::Ambient(a));
        }
        if let Some(e) = self.exposure {
            e.validate()?;
        }
        if self.threads == Some(0) {
            return Err(SettingsError::ZeroThreads);
        }
        Ok(())
    }
}

/// A render setting out of range.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SettingsError {
    /// A zero image dimension.
    #[error("image size {width}x{height} must be at least 1x1")]
    EmptyImage {
        /// Width asked for.
        width: u32,
        /// Height asked for.
        height: u32,
    },
    /// More pixels than accumulation can hold.
    #[error("image size {width}x{height} is too large (at most 2^26 pixels, e.g. 8192x8192)")]
    ImageTooLarge {
        /// Width asked for.
        width: u32,
        /// Height asked for.
        height: u32,
    },
    /// A zero macrocell size.
    #[error("macrocell size must be at least 1 voxel")]
    ZeroMacrocell,
    /// A unit distance that is not positive and finite.
    #[error("unit distance {0} must be positive and finite")]
    UnitDistance(f32),
    /// A non-finite background colour.
    #[error("background colour must be finite")]
    Background,
    /// A marching step that is not positive and finite.
    #[error("ray-marching step {0} must be positive and finite")]
    Step(f32),
    /// An early-termination alpha that is not positive.
    #[error("early termination alpha {0} must be positive")]
    EarlyTermination(f32),
    /// A negative or non-finite ambient term.
    #[error("ambient {0} must be finite and non-negative")]
    Ambient(f32),
    /// Zero render threads.
    #[error("thread count must be at least 1")]
    ZeroThreads,
    /// An exposure out of range.
    #[error(transparent)]
    Exposure(#[from] mdwt_core::light::ExposureError),
}
