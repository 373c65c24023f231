//! "auto or a number": the one parser for every setting that the library can choose itself
//! (resolution, level).

use std::fmt;
use std::str::FromStr;

/// A setting that is either chosen by the library (`Auto`) or given.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum AutoOr<T> {
    /// The library chooses (from the camera, for resolution and level).
    #[default]
    Auto,
    /// This value.
    Value(T),
}

impl<T: Copy> AutoOr<T> {
    /// The value, or None for `Auto`.
    pub fn value(self) -> Option<T> {
        match self {
            AutoOr::Auto => None,
            AutoOr::Value(v) => Some(v),
        }
    }
}

impl<T> From<Option<T>> for AutoOr<T> {
    fn from(v: Option<T>) -> Self {
        v.map_or(AutoOr::Auto, AutoOr::Value)
    }
}

impl<T: FromStr> FromStr for AutoOr<T> {
    type Err = String;
    /// `auto`, or whatever `T` parses.
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "auto" {
            return Ok(AutoOr::Auto);
        }
        s.parse()
            .map(AutoOr::Value)
            .map_err(|_| format!("{s}: expected auto or a number"))
    }
}

impl<T: fmt::Display> fmt::Display for AutoOr<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AutoOr::Auto => f.write_str("auto"),
            AutoOr::Value(v) => v.fmt(f),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::AutoOr;

    #[test]
    fn parses_auto_and_numbers() {
        assert_eq!("auto".parse::<AutoOr<u32>>(), Ok(AutoOr::Auto));
        assert_eq!("256".parse::<AutoOr<u32>>(), Ok(AutoOr::Value(256)));
        assert!("-1".parse::<AutoOr<u32>>().is_err());
        assert!("Auto".parse::<AutoOr<u32>>().is_err());
        assert_eq!(AutoOr::Value(7u32).to_string(), "7");
        assert_eq!(AutoOr::<u32>::Auto.to_string(), "auto");
    }
}
