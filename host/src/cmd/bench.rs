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
}

pub fn run(args: Args) -> Result<(), String> {
    let Args { batches, method } = args;

    if method != Some(Method::Surface) {
        omnisurf_eval::bench::command(batches)?;
    }
    if method != Some(Method::Lateral) {
        omnisurf_eval::bench_surface::command(batches)?;
    }
    Ok(())
}
