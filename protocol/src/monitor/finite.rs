//! Finds the first non-finite float in a value's serde form, and where it is.
//!
//! JSON has no NaN or infinity, and `serde_json` writes them as `null`, which changes the
//! meaning of an `Option` field instead of failing. This walks the value as a serializer
//! that writes nothing, so every float is seen, wherever it is nested (struct fields,
//! `Option`s, arrays, `Vec`s, maps, enum variants).

use std::fmt::{self, Write as _};

use serde::ser::{self, Serialize};

/// A non-finite float at `path` (`gates[0].bbox_px.x_min`), or the value's own `Serialize`
/// failing (left for the real encoder to report).
#[derive(Debug)]
pub(super) enum Found {
    NonFinite { path: String, value: f64 },
    Custom,
}

impl fmt::Display for Found {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Found::NonFinite { path, value } => write!(f, "{path} = {value}"),
            Found::Custom => f.write_str("Serialize failed"),
        }
    }
}

impl std::error::Error for Found {}

impl ser::Error for Found {
    fn custom<T: fmt::Display>(_: T) -> Self {
        Found::Custom
    }
}

/// `Err` with the path of the first non-finite float of `value`, in serialization order.
pub(super) fn check<T: Serialize + ?Sized>(value: &T) -> Result<(), Found> {
    let mut path = String::new();
    value.serialize(Check { path: &mut path })
}

struct Check<'a> {
    path: &'a mut String,
}

impl Check<'_> {
    fn float(self, value: f64) -> Result<(), Found> {
        if value.is_finite() {
            Ok(())
        } else {
            let path = if self.path.is_empty() { "(the message)".to_owned() } else { self.path.clone() };
            Err(Found::NonFinite { path, value })
        }
    }
}

/// Runs `f` with `segment` appended to the path, then restores it.
fn nested<R>(path: &mut String, segment: fmt::Arguments<'_>, f: impl FnOnce(Check<'_>) -> R) -> R {
    let len = path.len();
    // Writing into a String cannot fail.
    let _ = path.write_fmt(segment);
    let r = f(Check { path: &mut *path });
    path.truncate(len);
    r
}

fn field(path: &mut String, name: &str, value: &(impl Serialize + ?Sized)) -> Result<(), Found> {
    let dot = if path.is_empty() { "" } else { "." };
    nested(path, format_args!("{dot}{name}"), |c| value.serialize(c))
}

/// The compound serializers: fields, elements and map entries, each checked in turn.
struct Compound<'a> {
    path: &'a mut String,
    /// Length of the path before this compound appended to it (an enum variant's name).
    restore: usize,
    index: usize,
    /// The key of the map entry whose value comes next, as JSON text.
    key: String,
}

impl<'a> Check<'a> {
    fn compound(self) -> Compound<'a> {
        let restore = self.path.len();
        Compound { path: self.path, restore, index: 0, key: String::new() }
    }

    /// The compound of an enum variant: its fields' paths go through the variant's name.
    fn variant(self, name: &str) -> Compound<'a> {
        let restore = self.path.len();
        if restore > 0 {
            self.path.push('.');
        }
        self.path.push_str(name);
        Compound { path: self.path, restore, index: 0, key: String::new() }
    }
}

impl Compound<'_> {
    fn element(&mut self, value: &(impl Serialize + ?Sized)) -> Result<(), Found> {
        let i = self.index;
        self.index += 1;
        nested(self.path, format_args!("[{i}]"), |c| value.serialize(c))
    }
}

impl<'a> ser::Serializer for Check<'a> {
    type Ok = ();
    type Error = Found;
    type SerializeSeq = Compound<'a>;
    type SerializeTuple = Compound<'a>;
    type SerializeTupleStruct = Compound<'a>;
    type SerializeTupleVariant = Compound<'a>;
    type SerializeMap = Compound<'a>;
    type SerializeStruct = Compound<'a>;
    type SerializeStructVariant = Compound<'a>;

    fn serialize_f32(self, v: f32) -> Result<(), Found> {
        self.float(f64::from(v))
    }
    fn serialize_f64(self, v: f64) -> Result<(), Found> {
        self.float(v)
    }
    fn serialize_bool(self, _: bool) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_i8(self, _: i8) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_i16(self, _: i16) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_i32(self, _: i32) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_i64(self, _: i64) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_i128(self, _: i128) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_u8(self, _: u8) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_u16(self, _: u16) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_u32(self, _: u32) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_u64(self, _: u64) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_u128(self, _: u128) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_char(self, _: char) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_str(self, _: &str) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_bytes(self, _: &[u8]) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_none(self) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_some<T: Serialize + ?Sized>(self, value: &T) -> Result<(), Found> {
        value.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_unit_variant(self, _: &'static str, _: u32, _: &'static str) -> Result<(), Found> {
        Ok(())
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        value: &T,
    ) -> Result<(), Found> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        value: &T,
    ) -> Result<(), Found> {
        field(self.path, variant, value)
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Compound<'a>, Found> {
        Ok(self.compound())
    }
    fn serialize_tuple(self, _: usize) -> Result<Compound<'a>, Found> {
        Ok(self.compound())
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Result<Compound<'a>, Found> {
        Ok(self.compound())
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        _: usize,
    ) -> Result<Compound<'a>, Found> {
        Ok(self.variant(variant))
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Compound<'a>, Found> {
        Ok(self.compound())
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Compound<'a>, Found> {
        Ok(self.compound())
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
        _: usize,
    ) -> Result<Compound<'a>, Found> {
        Ok(self.variant(variant))
    }
}

impl ser::SerializeSeq for Compound<'_> {
    type Ok = ();
    type Error = Found;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Found> {
        self.element(value)
    }
    fn end(self) -> Result<(), Found> {
        Ok(())
    }
}

impl ser::SerializeTuple for Compound<'_> {
    type Ok = ();
    type Error = Found;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Found> {
        self.element(value)
    }
    fn end(self) -> Result<(), Found> {
        Ok(())
    }
}

impl ser::SerializeTupleStruct for Compound<'_> {
    type Ok = ();
    type Error = Found;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Found> {
        self.element(value)
    }
    fn end(self) -> Result<(), Found> {
        Ok(())
    }
}

impl ser::SerializeTupleVariant for Compound<'_> {
    type Ok = ();
    type Error = Found;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Found> {
        self.element(value)
    }
    fn end(self) -> Result<(), Found> {
        self.path.truncate(self.restore);
        Ok(())
    }
}

impl ser::SerializeMap for Compound<'_> {
    type Ok = ();
    type Error = Found;
    fn serialize_key<T: Serialize + ?Sized>(&mut self, key: &T) -> Result<(), Found> {
        nested(self.path, format_args!("[key]"), |c| key.serialize(c))?;
        self.key = serde_json::to_string(key).unwrap_or_else(|_| "?".to_owned());
        Ok(())
    }
    fn serialize_value<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Found> {
        let key = std::mem::take(&mut self.key);
        nested(self.path, format_args!("[{key}]"), |c| value.serialize(c))
    }
    fn end(self) -> Result<(), Found> {
        Ok(())
    }
}

impl ser::SerializeStruct for Compound<'_> {
    type Ok = ();
    type Error = Found;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, key: &'static str, value: &T) -> Result<(), Found> {
        field(self.path, key, value)
    }
    fn end(self) -> Result<(), Found> {
        Ok(())
    }
}

impl ser::SerializeStructVariant for Compound<'_> {
    type Ok = ();
    type Error = Found;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, key: &'static str, value: &T) -> Result<(), Found> {
        field(self.path, key, value)
    }
    fn end(self) -> Result<(), Found> {
        self.path.truncate(self.restore);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;

    #[derive(serde::Serialize)]
    enum Shape {
        Unit,
        Newtype(f64),
        Tuple(u8, f32),
        Struct { r: f64 },
    }

    #[derive(serde::Serialize)]
    struct Outer {
        n: u64,
        name: String,
        shapes: Vec<Shape>,
        by_name: BTreeMap<String, Option<f64>>,
        pair: (f32, [f64; 2]),
    }

    fn path_of<T: Serialize + ?Sized>(v: &T) -> Option<(String, String)> {
        match check(v) {
            Ok(()) => None,
            Err(Found::NonFinite { path, value }) => Some((path, value.to_string())),
            Err(Found::Custom) => Some(("custom".into(), String::new())),
        }
    }

    fn outer() -> Outer {
        Outer {
            n: 1,
            name: "x".into(),
            shapes: vec![Shape::Unit, Shape::Newtype(1.0), Shape::Tuple(2, 3.0), Shape::Struct { r: 4.0 }],
            by_name: BTreeMap::from([("a".to_owned(), None), ("b".to_owned(), Some(5.0))]),
            pair: (6.0, [7.0, 8.0]),
        }
    }

    #[test]
    fn finite_values_pass_and_the_first_non_finite_one_is_named() {
        assert!(path_of(&outer()).is_none());
        let at = |f: fn(&mut Outer)| {
            let mut o = outer();
            f(&mut o);
            path_of(&o).expect("must be found")
        };
        let s = |p: &str, v: &str| (p.to_owned(), v.to_owned());
        assert_eq!(at(|o| o.shapes[1] = Shape::Newtype(f64::NAN)), s("shapes[1].Newtype", "NaN"));
        assert_eq!(at(|o| o.shapes[2] = Shape::Tuple(0, f32::INFINITY)), s("shapes[2].Tuple[1]", "inf"));
        assert_eq!(
            at(|o| o.shapes[3] = Shape::Struct { r: f64::NEG_INFINITY }),
            s("shapes[3].Struct.r", "-inf")
        );
        assert_eq!(at(|o| *o.by_name.get_mut("b").unwrap() = Some(f64::NAN)), s("by_name[\"b\"]", "NaN"));
        assert_eq!(at(|o| o.pair.0 = f32::NAN), s("pair[0]", "NaN"));
        assert_eq!(at(|o| o.pair.1[1] = f64::INFINITY), s("pair[1][1]", "inf"));
        // Paths are restored after each variant: a later field is named from the root.
        assert_eq!(
            at(|o| {
                o.shapes = vec![Shape::Struct { r: 1.0 }, Shape::Tuple(0, 1.0)];
                o.pair.0 = f32::NAN;
            }),
            s("pair[0]", "NaN")
        );
        // The first one in serialization order.
        assert_eq!(
            at(|o| {
                o.shapes[1] = Shape::Newtype(f64::INFINITY);
                o.pair.0 = f32::NAN;
            }),
            s("shapes[1].Newtype", "inf")
        );
        assert_eq!(path_of(&f64::NAN), Some(s("(the message)", "NaN")));
        assert_eq!(path_of(&[Some(1.0), None, Some(f64::NAN)]), Some(s("[2]", "NaN")));
        assert_eq!(path_of(&BTreeMap::from([(1u8, -0.0f64)])), None);
    }
}
