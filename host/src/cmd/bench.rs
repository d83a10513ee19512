//! `omnisurf bench`: the core pipelines against a plain copy of what they read.

use super::Method;

#[derive(clap::Args)]
pub struct Args {
    /// Batches to take the median over.
    #[arg(long, default_value_t = 15)]
    pub batches: usize,
    /// Only this method's rows (default: both).
    #[arg(long, value_enum)]
    pub method: Option<Method>,
    /// The Zenoh latency's subscriber process, which the bench starts
    /// (KEY,listen=ENDPOINT; feature zenoh).
    #[arg(long, hide = true)]
    pub zenoh_subscriber: Option<String>,
}

pub fn run(args: Args) -> Result<(), String> {
    let Args {
        batches,
        method,
        zenoh_subscriber,
    } = args;
    if let Some(text) = zenoh_subscriber {
        return subscriber(&text);
    }

    if method != Some(Method::Surface) {
        omnisurf_eval::bench::command(batches).map_err(|e| e.to_string())?;
    }
    if method != Some(Method::Lateral) {
        omnisurf_eval::bench_surface::command(batches).map_err(|e| e.to_string())?;
    }
    Ok(())
}

#[cfg(feature = "zenoh")]
fn subscriber(text: &str) -> Result<(), String> {
    omnisurf_eval::bench_zenoh::subscriber(text).map_err(|e| e.to_string())
}

#[cfg(not(feature = "zenoh"))]
fn subscriber(_: &str) -> Result<(), String> {
    Err("--zenoh-subscriber: this build has no Zenoh (build with --features zenoh)".into())
}
