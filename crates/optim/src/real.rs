//! Serde for numbers that may be ±∞ or NaN (an optimizer is told −∞ for a failed
//! candidate): finite numbers as JSON numbers, the others as "inf", "-inf", "NaN", so
//! a checkpoint written as JSON reads back to the same bits. Binary formats (bincode)
//! hold every f64 as its bits.

use serde::{Deserialize, Deserializer, Serialize, Serializer};

struct Out<'a>(&'a f64);

impl Serialize for Out<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let x = *self.0;
        if x.is_finite() || !s.is_human_readable() {
            s.serialize_f64(x)
        } else if x.is_nan() {
            s.serialize_str("NaN")
        } else if x > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }
}

enum In {
    Number(f64),
    Text(String),
}

/// The human-readable forms: a JSON number or one of the three words.
#[derive(Deserialize)]
#[serde(untagged)]
enum Readable {
    Number(f64),
    Text(String),
}

impl<'de> Deserialize<'de> for In {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<In, D::Error> {
        if d.is_human_readable() {
            Ok(match Readable::deserialize(d)? {
                Readable::Number(x) => In::Number(x),
                Readable::Text(t) => In::Text(t),
            })
        } else {
            f64::deserialize(d).map(In::Number)
        }
    }
}

impl In {
    fn value<E: serde::de::Error>(self) -> Result<f64, E> {
        match self {
            In::Number(x) => Ok(x),
            In::Text(t) => match t.as_str() {
                "inf" => Ok(f64::INFINITY),
                "-inf" => Ok(f64::NEG_INFINITY),
                "NaN" => Ok(f64::NAN),
                other => Err(E::custom(format!("`{other}` is not a number"))),
            },
        }
    }
}

/// For `f64` fields.
pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
    Out(x).serialize(s)
}

/// For `f64` fields.
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    In::deserialize(d)?.value()
}

/// For `Vec<f64>` fields.
pub mod vec {
    use super::*;

    /// Serializes each number.
    pub fn serialize<S: Serializer>(xs: &[f64], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(xs.iter().map(Out))
    }

    /// Reads each number.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Vec::<In>::deserialize(d)?
            .into_iter()
            .map(In::value)
            .collect()
    }
}

/// For `Option<f64>` fields.
pub mod option {
    use super::*;

    /// Serializes the number, or null.
    pub fn serialize<S: Serializer>(x: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        x.as_ref().map(Out).serialize(s)
    }

    /// Reads the number, or null.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        Option::<In>::deserialize(d)?.map(In::value).transpose()
    }
}

#[cfg(test)]
mod tests {
    #[derive(serde::Serialize, serde::Deserialize, PartialEq, Debug)]
    struct Holder {
        #[serde(with = "super")]
        x: f64,
        #[serde(with = "super::vec")]
        xs: Vec<f64>,
        #[serde(with = "super::option")]
        maybe: Option<f64>,
    }

    #[test]
    fn non_finite_numbers_survive_json() {
        let h = Holder {
            x: f64::NEG_INFINITY,
            xs: vec![1.5, f64::INFINITY, 0.1 + 0.2],
            maybe: Some(f64::NAN),
        };
        let text = serde_json::to_string(&h).unwrap();
        assert_eq!(
            text,
            r#"{"x":"-inf","xs":[1.5,"inf",0.30000000000000004],"maybe":"NaN"}"#
        );
        let back: Holder = serde_json::from_str(&text).unwrap();
        assert_eq!(back.x, f64::NEG_INFINITY);
        assert_eq!(back.xs[..2], h.xs[..2]);
        assert_eq!(back.xs[2].to_bits(), h.xs[2].to_bits());
        assert!(back.maybe.unwrap().is_nan());
    }
}
