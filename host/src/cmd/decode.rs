//! `omnisurf decode`: the messages of a serial or CAN capture, with bad
//! CRCs, sequence gaps and stale heartbeats flagged.

use std::path::PathBuf;

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum CaptureFormat {
    /// COBS-framed binary wire messages, as a serial sink writes them.
    Binary,
    /// SLCAN (Lawicel) text lines.
    Slcan,
    /// candump log lines: `(t) can0 123#DEADBEEF`.
    Candump,
}

#[derive(clap::Args)]
pub struct Args {
    /// What the capture holds.
    #[arg(long, value_enum)]
    pub format: CaptureFormat,
    /// The capture file.
    pub file: PathBuf,
    /// CAN base identifier (slcan and candump captures).
    #[arg(long, default_value = "0x300")]
    pub base: String,
    /// CAN identifiers are 29-bit.
    #[arg(long)]
    pub extended: bool,
}

pub fn run(args: Args) -> Result<(), String> {
    let Args {
        format,
        file,
        base,
        extended,
    } = args;

    let bytes = std::fs::read(&file).map_err(|e| format!("{}: {e}", file.display()))?;
    let stdout = std::io::stdout().lock();
    let io = |e: std::io::Error| format!("writing: {e}");
    match format {
        CaptureFormat::Binary => {
            omnisurf_serial::decode::decode_to(&bytes, stdout).map_err(io)?;
        }
        CaptureFormat::Slcan | CaptureFormat::Candump => {
            let text = String::from_utf8_lossy(&bytes);
            let base = u32::from_str_radix(base.trim_start_matches("0x"), 16).map_err(|_| {
                format!("base `{base}`: expected a hexadecimal CAN identifier such as 0x300")
            })?;
            let ids = omnisurf_core::wire::can::CanConfig::new_checked(base, extended)
                .map_err(|e| e.to_string())?;
            let decoded = match format {
                CaptureFormat::Slcan => omnisurf_can::decode::decode_slcan(&text, ids),
                _ => omnisurf_can::decode::decode_candump(&text, ids),
            };
            omnisurf_can::decode::write_report(&decoded, stdout).map_err(io)?;
        }
    }
    Ok(())
}
