//! Targets as people type them: `X,Y` on the command line, one `x y` a line in a targets
//! file (`#` starts a comment). Free of Bevy, like the arm-file reader.

use bevy_ik2d::solver::MAX_COORDINATE;

/// A point from `X,Y` or `X Y`, each a finite number within ±1e12 (so that distances to
/// it stay finite).
pub fn parse_point(s: &str) -> Result<(f64, f64), String> {
    let parts: Vec<&str> = s.split([',', ' ']).filter(|p| !p.is_empty()).collect();
    let [x, y] = parts.as_slice() else {
        return Err(format!("expected X,Y, got {s:?}"));
    };
    let num = |v: &str| {
        v.trim()
            .parse::<f64>()
            .ok()
            .filter(|f| f.abs() <= MAX_COORDINATE)
            .ok_or_else(|| format!("{v:?} is not a finite number within ±1e12"))
    };
    Ok((num(x)?, num(y)?))
}

/// One line of a targets file: `None` when it holds nothing but blanks or a comment, else
/// its point or what is wrong with it.
pub fn parse_line(line: &str) -> Option<Result<(f64, f64), String>> {
    let text = line.split('#').next().unwrap_or("").trim();
    (!text.is_empty()).then(|| parse_point(text))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_parse_with_comma_or_space_and_reject_junk() {
        assert_eq!(parse_point("1.5,-2").unwrap(), (1.5, -2.0));
        assert_eq!(parse_point("1.5 -2").unwrap(), (1.5, -2.0));
        assert!(parse_point("1.5").is_err());
        assert!(
            parse_point("a,b")
                .unwrap_err()
                .contains("not a finite number")
        );
        assert!(parse_point("nan,0").is_err());
        assert!(parse_point("1e308,1e308").is_err());
        assert!(parse_point("1e12,-1e12").is_ok());
    }

    #[test]
    fn comments_and_blank_lines_hold_no_target() {
        assert_eq!(parse_line("   # a comment"), None);
        assert_eq!(parse_line(""), None);
        assert_eq!(parse_line("1 2 # there"), Some(Ok((1.0, 2.0))));
        assert!(matches!(parse_line("1 2 3"), Some(Err(_))));
    }
}
