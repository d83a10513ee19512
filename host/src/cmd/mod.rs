//! One module per subcommand: its options (clap) and what it does, over the
//! libraries.

pub mod bench;
pub mod calibrate;
pub mod console;
pub mod decode;
pub mod eval;
pub mod record;
pub mod run;
pub mod sim;

/// The two methods.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// TR-459: the camera looks along a flat surface.
    Lateral,
    /// Omni-surface: the camera looks at a surface of any shape.
    Surface,
}

impl From<Method> for omnisurf_console::guide::GuideMethod {
    fn from(m: Method) -> Self {
        match m {
            Method::Lateral => Self::Lateral,
            Method::Surface => Self::Surface,
        }
    }
}

/// The surface method's model of the empty surface.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum SurfaceModelArg {
    /// B-spline surface fitted to the empty surface (the paper's method).
    Bspline,
    /// Per-pixel background mean and spread (the baseline).
    Background,
}

impl From<SurfaceModelArg> for omnisurf_calib::calibrate_surface::ModelChoice {
    fn from(m: SurfaceModelArg) -> Self {
        match m {
            SurfaceModelArg::Bspline => Self::BSpline,
            SurfaceModelArg::Background => Self::Background,
        }
    }
}
