//! Render settings and the method table of SPEC section 4.

use glam::Vec3;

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
}

impl Method {
    /// Every method, in SPEC order.
    pub const ALL: [Method; 6] = [
        Method::Ndda,
        Method::OneDda,
        Method::OneDdaClocks,
        Method::Cumulative,
        Method::BlendMax,
        Method::BlendMix,
    ];

    /// The methods that estimate the density blend.
    pub const DENSITY: [Method; 4] = [
        Method::Ndda,
        Method::OneDda,
        Method::OneDdaClocks,
        Method::Cumulative,
    ];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Method::Ndda => "ndda",
            Method::OneDda => "1dda",
            Method::OneDdaClocks => "1dda-clocks",
            Method::Cumulative => "cumulative",
            Method::BlendMax => "blend-max",
            Method::BlendMix => "blend-mix",
        }
    }

    /// Parses a command-line name.
    pub fn parse(name: &str) -> Option<Method> {
        Method::ALL.into_iter().find(|m| m.name() == name)
    }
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
    /// Macrocell edge in voxels, for instances that do not set their own.
    pub macrocell_size: u32,
    /// Background colour; `None` uses the scene's, else black.
    pub background: Option<Vec3>,
    /// World units per unit of TF opacity; `None` uses the scene's, else 1.
    pub unit_distance: Option<f32>,
    /// Render threads; `None` uses every core.
    pub threads: Option<usize>,
    /// Jitter sample positions over the pixel (SPEC section 5); off samples centres.
    pub jitter: bool,
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            width: 512,
            height: 512,
            spp: 16,
            method: Method::OneDda,
            seed: 0,
            macrocell_size: 8,
            background: None,
            unit_distance: None,
            threads: None,
            jitter: true,
        }
    }
}

impl RenderSettings {
    /// Checks ranges a user can get wrong.
    pub fn validate(&self) -> Result<(), String> {
        if self.width == 0 || self.height == 0 {
            return Err(format!(
                "image size {}x{} must be at least 1x1",
                self.width, self.height
            ));
        }
        if (self.width as u64) * (self.height as u64) > (1 << 28) {
            return Err(format!(
                "image size {}x{} is too large (at most 2^28 pixels)",
                self.width, self.height
            ));
        }
        if self.macrocell_size == 0 {
            return Err("macrocell size must be at least 1 voxel".into());
        }
        if let Some(d) = self.unit_distance {
            if !(d.is_finite() && d > 0.0) {
                return Err(format!("unit distance {d} must be positive and finite"));
            }
        }
        if let Some(b) = self.background {
            if !b.is_finite() {
                return Err("background colour must be finite".into());
            }
        }
        if self.threads == Some(0) {
            return Err("thread count must be at least 1".into());
        }
        Ok(())
    }
}
