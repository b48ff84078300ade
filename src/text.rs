//! Values as messages show them: capped, so a hostile input (a 10 MB string, 1e300) never
//! floods the importer's log with its full text. Every message of the FMI core and the models
//! that echoes an input uses these.

/// The most characters of a string a message echoes.
pub const ECHO_MAX_CHARS: usize = 120;

/// A string for a message: quoted (escapes as Rust's `{:?}`), its first [`ECHO_MAX_CHARS`]
/// characters and its length in bytes when it is longer.
pub fn echo(text: &str) -> String {
    match text.char_indices().nth(ECHO_MAX_CHARS) {
        None => format!("{text:?}"),
        Some((cut, _)) => format!("{:?}… ({} bytes)", &text[..cut], text.len()),
    }
}

/// A number for a message: as Rust writes it when that is short (0.025, 3600, -50), else in
/// exponent form (1e300, not its 301 digits; 1.2345678901234567e-5).
pub fn short_number(value: f64) -> String {
    let plain = value.to_string();
    if plain.len() <= 16 {
        plain
    } else {
        format!("{value:e}")
    }
}

/// A count for a message: its digits below 10^15 (745, not 7.45e2), else in exponent form.
pub fn short_count(count: f64) -> String {
    if count.abs() < 1e15 {
        format!("{count:.0}")
    } else {
        format!("{count:e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_values_are_capped_and_short_ones_kept() {
        assert_eq!(echo("inflow.csv"), "\"inflow.csv\"");
        let long = "x".repeat(10 << 20);
        let shown = echo(&long);
        assert!(shown.len() < 200, "{}", shown.len());
        assert!(shown.ends_with("… (10485760 bytes)"), "{shown}");
        assert_eq!(
            echo(&"é".repeat(200)).chars().filter(|&c| c == 'é').count(),
            120
        );
        assert_eq!(short_number(0.025), "0.025");
        assert_eq!(short_number(-50.0), "-50");
        assert_eq!(short_number(1e300), "1e300");
        assert_eq!(short_number(-1e9), "-1000000000");
        assert_eq!(short_number(f64::NAN), "NaN");
        assert_eq!(short_count(745.0), "745");
        assert_eq!(short_count(2.7e296), "2.7e296");
    }
}
