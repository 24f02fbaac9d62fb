//! JSON that keeps NaN and ±∞.
//!
//! JSON has no number for NaN or ±∞, and serde_json writes them as `null`, which a plain
//! `f64` field then refuses to read: one undefined value (the objective of a solve whose
//! first evaluation failed) made a whole record unreadable. Records are therefore written
//! with every non-finite number as one of the strings `"NaN"`, `"Infinity"`, `"-Infinity"`
//! (the spellings of JavaScript and of Python's `json` module), and read back with those
//! strings, and `null` where a number is expected (records written before), as the
//! numbers they stand for. Nothing else changes: a finite number is written and read as
//! serde_json does it, to the last bit.

use serde::de::{self, DeserializeOwned, DeserializeSeed, IntoDeserializer, MapAccess, SeqAccess, Visitor};
use serde::ser::{self, Serialize, Serializer};
use serde_json::Value;

/// `value` as a JSON value, non-finite numbers as strings.
///
/// # Errors
/// What serde_json refuses (a map with keys that are not strings).
pub fn to_value<T: Serialize + ?Sized>(value: &T) -> Result<Value, serde_json::Error> {
    serde_json::to_value(Tagged(value))
}

/// Read a `T` from JSON text written by [`to_value`] (or by plain serde_json).
///
/// # Errors
/// Text that is not JSON, or JSON that is not a `T`.
pub fn from_str<T: DeserializeOwned>(text: &str) -> Result<T, serde_json::Error> {
    from_value(serde_json::from_str(text)?)
}

/// Read a `T` from a JSON value written by [`to_value`] (or by plain serde_json).
///
/// # Errors
/// JSON that is not a `T`.
pub fn from_value<T: DeserializeOwned>(value: Value) -> Result<T, serde_json::Error> {
    T::deserialize(Lenient(value))
}

/// How a non-finite number is written.
fn tag(v: f64) -> &'static str {
    if v.is_nan() {
        "NaN"
    } else if v > 0.0 {
        "Infinity"
    } else {
        "-Infinity"
    }
}

/// The number a string stands for, if it is one of the non-finite spellings.
fn untag(s: &str) -> Option<f64> {
    match s {
        "NaN" | "nan" => Some(f64::NAN),
        "Infinity" | "+Infinity" | "inf" | "+inf" => Some(f64::INFINITY),
        "-Infinity" | "-inf" => Some(f64::NEG_INFINITY),
        _ => None,
    }
}

/// A value serialised with non-finite numbers as strings.
struct Tagged<'a, T: ?Sized>(&'a T);

impl<T: Serialize + ?Sized> Serialize for Tagged<'_, T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.0.serialize(Tagging(s))
    }
}

/// A serializer (or one of its compound parts) that writes non-finite numbers as strings
/// and passes everything else on to the one it wraps.
struct Tagging<S>(S);

impl<S: Serializer> Serializer for Tagging<S> {
    type Ok = S::Ok;
    type Error = S::Error;
    type SerializeSeq = Tagging<S::SerializeSeq>;
    type SerializeTuple = Tagging<S::SerializeTuple>;
    type SerializeTupleStruct = Tagging<S::SerializeTupleStruct>;
    type SerializeTupleVariant = Tagging<S::SerializeTupleVariant>;
    type SerializeMap = Tagging<S::SerializeMap>;
    type SerializeStruct = Tagging<S::SerializeStruct>;
    type SerializeStructVariant = Tagging<S::SerializeStructVariant>;

    fn serialize_f64(self, v: f64) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            self.0.serialize_f64(v)
        } else {
            self.0.serialize_str(tag(v))
        }
    }
    fn serialize_f32(self, v: f32) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            self.0.serialize_f32(v)
        } else {
            self.0.serialize_str(tag(f64::from(v)))
        }
    }
    fn serialize_bool(self, v: bool) -> Result<S::Ok, S::Error> {
        self.0.serialize_bool(v)
    }
    fn serialize_i8(self, v: i8) -> Result<S::Ok, S::Error> {
        self.0.serialize_i8(v)
    }
    fn serialize_i16(self, v: i16) -> Result<S::Ok, S::Error> {
        self.0.serialize_i16(v)
    }
    fn serialize_i32(self, v: i32) -> Result<S::Ok, S::Error> {
        self.0.serialize_i32(v)
    }
    fn serialize_i64(self, v: i64) -> Result<S::Ok, S::Error> {
        self.0.serialize_i64(v)
    }
    fn serialize_i128(self, v: i128) -> Result<S::Ok, S::Error> {
        self.0.serialize_i128(v)
    }
    fn serialize_u8(self, v: u8) -> Result<S::Ok, S::Error> {
        self.0.serialize_u8(v)
    }
    fn serialize_u16(self, v: u16) -> Result<S::Ok, S::Error> {
        self.0.serialize_u16(v)
    }
    fn serialize_u32(self, v: u32) -> Result<S::Ok, S::Error> {
        self.0.serialize_u32(v)
    }
    fn serialize_u64(self, v: u64) -> Result<S::Ok, S::Error> {
        self.0.serialize_u64(v)
    }
    fn serialize_u128(self, v: u128) -> Result<S::Ok, S::Error> {
        self.0.serialize_u128(v)
    }
    fn serialize_char(self, v: char) -> Result<S::Ok, S::Error> {
        self.0.serialize_char(v)
    }
    fn serialize_str(self, v: &str) -> Result<S::Ok, S::Error> {
        self.0.serialize_str(v)
    }
    fn serialize_bytes(self, v: &[u8]) -> Result<S::Ok, S::Error> {
        self.0.serialize_bytes(v)
    }
    fn serialize_none(self) -> Result<S::Ok, S::Error> {
        self.0.serialize_none()
    }
    fn serialize_some<T: Serialize + ?Sized>(self, v: &T) -> Result<S::Ok, S::Error> {
        self.0.serialize_some(&Tagged(v))
    }
    fn serialize_unit(self) -> Result<S::Ok, S::Error> {
        self.0.serialize_unit()
    }
    fn serialize_unit_struct(self, name: &'static str) -> Result<S::Ok, S::Error> {
        self.0.serialize_unit_struct(name)
    }
    fn serialize_unit_variant(self, name: &'static str, index: u32, variant: &'static str) -> Result<S::Ok, S::Error> {
        self.0.serialize_unit_variant(name, index, variant)
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(self, name: &'static str, v: &T) -> Result<S::Ok, S::Error> {
        self.0.serialize_newtype_struct(name, &Tagged(v))
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        name: &'static str,
        index: u32,
        variant: &'static str,
        v: &T,
    ) -> Result<S::Ok, S::Error> {
        self.0.serialize_newtype_variant(name, index, variant, &Tagged(v))
    }
    fn serialize_seq(self, len: Option<usize>) -> Result<Self::SerializeSeq, S::Error> {
        self.0.serialize_seq(len).map(Tagging)
    }
    fn serialize_tuple(self, len: usize) -> Result<Self::SerializeTuple, S::Error> {
        self.0.serialize_tuple(len).map(Tagging)
    }
    fn serialize_tuple_struct(self, name: &'static str, len: usize) -> Result<Self::SerializeTupleStruct, S::Error> {
        self.0.serialize_tuple_struct(name, len).map(Tagging)
    }
    fn serialize_tuple_variant(
        self,
        name: &'static str,
        index: u32,
        variant: &'static str,
        len: usize,
    ) -> Result<Self::SerializeTupleVariant, S::Error> {
        self.0.serialize_tuple_variant(name, index, variant, len).map(Tagging)
    }
    fn serialize_map(self, len: Option<usize>) -> Result<Self::SerializeMap, S::Error> {
        self.0.serialize_map(len).map(Tagging)
    }
    fn serialize_struct(self, name: &'static str, len: usize) -> Result<Self::SerializeStruct, S::Error> {
        self.0.serialize_struct(name, len).map(Tagging)
    }
    fn serialize_struct_variant(
        self,
        name: &'static str,
        index: u32,
        variant: &'static str,
        len: usize,
    ) -> Result<Self::SerializeStructVariant, S::Error> {
        self.0.serialize_struct_variant(name, index, variant, len).map(Tagging)
    }
    fn is_human_readable(&self) -> bool {
        self.0.is_human_readable()
    }
}

/// The compound parts of [`Tagging`] whose items are values (sequences, tuples) or
/// unnamed fields: each item is passed on tagged.
macro_rules! tag_items {
    ($part:ident, $item:ident) => {
        impl<S: ser::$part> ser::$part for Tagging<S> {
            type Ok = S::Ok;
            type Error = S::Error;
            fn $item<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), S::Error> {
                self.0.$item(&Tagged(v))
            }
            fn end(self) -> Result<S::Ok, S::Error> {
                self.0.end()
            }
        }
    };
}

/// The compound parts of [`Tagging`] with named fields: each field's value is passed on
/// tagged.
macro_rules! tag_named_fields {
    ($part:ident) => {
        impl<S: ser::$part> ser::$part for Tagging<S> {
            type Ok = S::Ok;
            type Error = S::Error;
            fn serialize_field<T: Serialize + ?Sized>(&mut self, key: &'static str, v: &T) -> Result<(), S::Error> {
                self.0.serialize_field(key, &Tagged(v))
            }
            fn skip_field(&mut self, key: &'static str) -> Result<(), S::Error> {
                self.0.skip_field(key)
            }
            fn end(self) -> Result<S::Ok, S::Error> {
                self.0.end()
            }
        }
    };
}

tag_items!(SerializeSeq, serialize_element);
tag_items!(SerializeTuple, serialize_element);
tag_items!(SerializeTupleStruct, serialize_field);
tag_items!(SerializeTupleVariant, serialize_field);
tag_named_fields!(SerializeStruct);
tag_named_fields!(SerializeStructVariant);

impl<S: ser::SerializeMap> ser::SerializeMap for Tagging<S> {
    type Ok = S::Ok;
    type Error = S::Error;
    fn serialize_key<T: Serialize + ?Sized>(&mut self, k: &T) -> Result<(), S::Error> {
        self.0.serialize_key(k)
    }
    fn serialize_value<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), S::Error> {
        self.0.serialize_value(&Tagged(v))
    }
    fn end(self) -> Result<S::Ok, S::Error> {
        self.0.end()
    }
}

/// A JSON value read with the non-finite spellings (and `null`) accepted where a number is
/// expected, at any depth.
struct Lenient(Value);

impl<'de> de::Deserializer<'de> for Lenient {
    type Error = serde_json::Error;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Array(items) => visitor.visit_seq(Items(items.into_iter())),
            Value::Object(map) => visitor.visit_map(Entries { entries: map.into_iter(), value: None }),
            other => other.deserialize_any(visitor),
        }
    }
    fn deserialize_f64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => visitor.visit_f64(f64::NAN),
            Value::String(s) => match untag(&s) {
                Some(x) => visitor.visit_f64(x),
                None => Value::String(s).deserialize_f64(visitor),
            },
            other => other.deserialize_f64(visitor),
        }
    }
    fn deserialize_f32<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Self::Error> {
        self.deserialize_f64(visitor)
    }
    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Self::Error> {
        match self.0 {
            Value::Null => visitor.visit_none(),
            other => visitor.visit_some(Lenient(other)),
        }
    }
    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        visitor: V,
    ) -> Result<V::Value, Self::Error> {
        visitor.visit_newtype_struct(self)
    }
    fn deserialize_enum<V: Visitor<'de>>(
        self,
        name: &'static str,
        variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, Self::Error> {
        self.0.deserialize_enum(name, variants, visitor)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 char str string bytes byte_buf unit unit_struct seq tuple
        tuple_struct map struct identifier ignored_any
    }
}

/// The items of a JSON array, each read leniently.
struct Items(std::vec::IntoIter<Value>);

impl<'de> SeqAccess<'de> for Items {
    type Error = serde_json::Error;
    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<Option<T::Value>, Self::Error> {
        self.0.next().map(|v| seed.deserialize(Lenient(v))).transpose()
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.0.len())
    }
}

/// The entries of a JSON object, each value read leniently.
struct Entries {
    entries: serde_json::map::IntoIter,
    value: Option<Value>,
}

impl<'de> MapAccess<'de> for Entries {
    type Error = serde_json::Error;
    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, Self::Error> {
        match self.entries.next() {
            Some((k, v)) => {
                self.value = Some(v);
                seed.deserialize(k.into_deserializer()).map(Some)
            }
            None => Ok(None),
        }
    }
    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, Self::Error> {
        let v = self.value.take().ok_or_else(|| de::Error::custom("a value was asked for before its key"))?;
        seed.deserialize(Lenient(v))
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.entries.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    #[derive(Debug, serde::Serialize, serde::Deserialize)]
    struct Inner {
        x: f64,
        maybe: Option<f64>,
        pair: [f64; 2],
    }

    #[derive(Debug, serde::Serialize, serde::Deserialize)]
    struct Outer {
        name: String,
        count: usize,
        value: f64,
        rates: BTreeMap<String, f64>,
        inner: Vec<Inner>,
        absent: Option<f64>,
    }

    fn same(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    #[test]
    fn non_finite_numbers_round_trip_at_any_depth_and_finite_ones_to_the_bit() {
        let o = Outer {
            name: "NaN".into(),
            count: 3,
            value: f64::NAN,
            rates: [("a".to_string(), f64::INFINITY), ("b".to_string(), 0.1 + 0.2)].into_iter().collect(),
            inner: vec![Inner { x: f64::NEG_INFINITY, maybe: Some(f64::NAN), pair: [1e-300, f64::INFINITY] }],
            absent: None,
        };
        let v = to_value(&o).unwrap();
        assert_eq!(v["value"], "NaN");
        assert_eq!(v["rates"]["a"], "Infinity");
        assert_eq!(v["inner"][0]["x"], "-Infinity");
        assert!(v["absent"].is_null());
        let text = serde_json::to_string_pretty(&v).unwrap();
        let back: Outer = from_str(&text).unwrap();
        assert_eq!(back.name, "NaN", "a string stays a string");
        assert_eq!(back.count, 3);
        assert!(back.value.is_nan());
        assert!(same(back.rates["a"], f64::INFINITY) && same(back.rates["b"], 0.1 + 0.2));
        assert!(same(back.inner[0].x, f64::NEG_INFINITY) && back.inner[0].maybe.is_some_and(f64::is_nan));
        assert!(same(back.inner[0].pair[0], 1e-300) && same(back.inner[0].pair[1], f64::INFINITY));
        assert!(back.absent.is_none());
    }

    #[test]
    fn null_reads_as_nan_where_a_number_is_expected_and_other_strings_are_refused() {
        let old = r#"{"name":"a","count":1,"value":null,"rates":{"a":null},"inner":[],"absent":null}"#;
        assert!(serde_json::from_str::<Outer>(old).is_err(), "plain serde_json refuses it");
        let back: Outer = from_str(old).unwrap();
        assert!(back.value.is_nan() && back.rates["a"].is_nan() && back.absent.is_none());
        let bad = r#"{"name":"a","count":1,"value":"many","rates":{},"inner":[],"absent":null}"#;
        let e = from_str::<Outer>(bad).unwrap_err().to_string();
        assert!(e.contains("invalid type: string \"many\""), "{e}");
    }
}
