//! A progress bar on a terminal (hidden otherwise, and under CI).

/// A progress bar on stderr when it is a terminal, else nothing.
pub fn bar(len: u64, what: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    // A source of unknown length (a camera): a running count instead of a bar.
    let template = if len == 0 {
        format!("{{spinner}} {{pos}} {what} {{msg}}")
    } else {
        format!("{{bar:40}} {{pos}}/{{len}} {what} {{eta}} {{msg}}")
    };
    let bar = indicatif::ProgressBar::new(len);
    if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
        bar.set_style(style);
    }
    bar
}
