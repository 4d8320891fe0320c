//! Typed scalar values: the arguments of events, the values of telemetry channels and of
//! parameters. A closed set of types, so the ground can decode anything from the dictionary.

use serde::{Deserialize, Serialize};

/// A typed scalar.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Value {
    /// A boolean.
    Bool(bool),
    /// An unsigned 8-bit integer.
    U8(u8),
    /// An unsigned 16-bit integer.
    U16(u16),
    /// An unsigned 32-bit integer.
    U32(u32),
    /// An unsigned 64-bit integer.
    U64(u64),
    /// A signed 8-bit integer.
    I8(i8),
    /// A signed 16-bit integer.
    I16(i16),
    /// A signed 32-bit integer.
    I32(i32),
    /// A signed 64-bit integer.
    I64(i64),
    /// A 32-bit float.
    F32(f32),
    /// A 64-bit float.
    F64(f64),
}

/// The type of a [`Value`], as listed in the dictionary.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ValueType {
    /// `bool`
    Bool,
    /// `u8`
    U8,
    /// `u16`
    U16,
    /// `u32`
    U32,
    /// `u64`
    U64,
    /// `i8`
    I8,
    /// `i16`
    I16,
    /// `i32`
    I32,
    /// `i64`
    I64,
    /// `f32`
    F32,
    /// `f64`
    F64,
}

impl ValueType {
    /// The type named `name` (its Rust name), if it is a scalar.
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "bool" => Self::Bool,
            "u8" => Self::U8,
            "u16" => Self::U16,
            "u32" => Self::U32,
            "u64" => Self::U64,
            "i8" => Self::I8,
            "i16" => Self::I16,
            "i32" => Self::I32,
            "i64" => Self::I64,
            "f32" => Self::F32,
            "f64" => Self::F64,
            _ => return None,
        })
    }

    /// The Rust name of the type, as in the dictionary.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Bool => "bool",
            Self::U8 => "u8",
            Self::U16 => "u16",
            Self::U32 => "u32",
            Self::U64 => "u64",
            Self::I8 => "i8",
            Self::I16 => "i16",
            Self::I32 => "i32",
            Self::I64 => "i64",
            Self::F32 => "f32",
            Self::F64 => "f64",
        }
    }
}

impl Value {
    /// The type of this value.
    #[inline]
    pub const fn ty(&self) -> ValueType {
        match self {
            Self::Bool(_) => ValueType::Bool,
            Self::U8(_) => ValueType::U8,
            Self::U16(_) => ValueType::U16,
            Self::U32(_) => ValueType::U32,
            Self::U64(_) => ValueType::U64,
            Self::I8(_) => ValueType::I8,
            Self::I16(_) => ValueType::I16,
            Self::I32(_) => ValueType::I32,
            Self::I64(_) => ValueType::I64,
            Self::F32(_) => ValueType::F32,
            Self::F64(_) => ValueType::F64,
        }
    }

    /// The value as an `f64` (booleans are 0 or 1), for plots, CSV columns and range checks.
    pub fn as_f64(&self) -> f64 {
        match *self {
            Self::Bool(b) => f64::from(u8::from(b)),
            Self::U8(v) => f64::from(v),
            Self::U16(v) => f64::from(v),
            Self::U32(v) => f64::from(v),
            Self::U64(v) => v as f64,
            Self::I8(v) => f64::from(v),
            Self::I16(v) => f64::from(v),
            Self::I32(v) => f64::from(v),
            Self::I64(v) => v as f64,
            Self::F32(v) => f64::from(v),
            Self::F64(v) => v,
        }
    }

    /// True when both values have the same type and `lo <= self <= hi` in that type.
    /// NaN is never in range.
    pub fn in_range(&self, lo: &Value, hi: &Value) -> bool {
        use core::cmp::Ordering::{Equal, Greater, Less};
        if self.ty() != lo.ty() || self.ty() != hi.ty() {
            return false;
        }
        let ge = matches!(self.partial_cmp_same(lo), Some(Greater | Equal));
        let le = matches!(self.partial_cmp_same(hi), Some(Less | Equal));
        ge && le
    }

    fn partial_cmp_same(&self, o: &Value) -> Option<core::cmp::Ordering> {
        match (self, o) {
            (Self::Bool(a), Self::Bool(b)) => a.partial_cmp(b),
            (Self::U8(a), Self::U8(b)) => a.partial_cmp(b),
            (Self::U16(a), Self::U16(b)) => a.partial_cmp(b),
            (Self::U32(a), Self::U32(b)) => a.partial_cmp(b),
            (Self::U64(a), Self::U64(b)) => a.partial_cmp(b),
            (Self::I8(a), Self::I8(b)) => a.partial_cmp(b),
            (Self::I16(a), Self::I16(b)) => a.partial_cmp(b),
            (Self::I32(a), Self::I32(b)) => a.partial_cmp(b),
            (Self::I64(a), Self::I64(b)) => a.partial_cmp(b),
            (Self::F32(a), Self::F32(b)) => a.partial_cmp(b),
            (Self::F64(a), Self::F64(b)) => a.partial_cmp(b),
            _ => None,
        }
    }

    /// The value's bits in a `u64`: integers zero- or sign-extended, floats by their IEEE
    /// bits, booleans 0 or 1. [`Value::from_bits`] inverts it.
    #[inline]
    pub const fn to_bits(&self) -> u64 {
        match *self {
            Self::Bool(b) => b as u64,
            Self::U8(v) => v as u64,
            Self::U16(v) => v as u64,
            Self::U32(v) => v as u64,
            Self::U64(v) => v,
            Self::I8(v) => v as i64 as u64,
            Self::I16(v) => v as i64 as u64,
            Self::I32(v) => v as i64 as u64,
            Self::I64(v) => v as u64,
            Self::F32(v) => v.to_bits() as u64,
            Self::F64(v) => v.to_bits(),
        }
    }

    /// The value of type `ty` whose [`to_bits`](Value::to_bits) are `bits` (higher bits
    /// than the type has are ignored).
    #[inline]
    // Keeping only the type's low bits is the point (the inverse of `to_bits`).
    #[allow(clippy::cast_possible_truncation)]
    pub const fn from_bits(ty: ValueType, bits: u64) -> Value {
        match ty {
            ValueType::Bool => Self::Bool(bits & 1 != 0),
            ValueType::U8 => Self::U8(bits as u8),
            ValueType::U16 => Self::U16(bits as u16),
            ValueType::U32 => Self::U32(bits as u32),
            ValueType::U64 => Self::U64(bits),
            ValueType::I8 => Self::I8(bits as i8),
            ValueType::I16 => Self::I16(bits as i16),
            ValueType::I32 => Self::I32(bits as i32),
            ValueType::I64 => Self::I64(bits as i64),
            ValueType::F32 => Self::F32(f32::from_bits(bits as u32)),
            ValueType::F64 => Self::F64(f64::from_bits(bits)),
        }
    }

    /// Bitwise equality (so an update-on-change channel sees NaN to NaN as no change, and
    /// 0.0 to -0.0 as a change).
    pub fn bits_eq(&self, o: &Value) -> bool {
        match (self, o) {
            (Self::F32(a), Self::F32(b)) => a.to_bits() == b.to_bits(),
            (Self::F64(a), Self::F64(b)) => a.to_bits() == b.to_bits(),
            _ => self == o,
        }
    }
}

impl core::fmt::Display for Value {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Bool(v) => write!(f, "{v}"),
            Self::U8(v) => write!(f, "{v}"),
            Self::U16(v) => write!(f, "{v}"),
            Self::U32(v) => write!(f, "{v}"),
            Self::U64(v) => write!(f, "{v}"),
            Self::I8(v) => write!(f, "{v}"),
            Self::I16(v) => write!(f, "{v}"),
            Self::I32(v) => write!(f, "{v}"),
            Self::I64(v) => write!(f, "{v}"),
            Self::F32(v) => write!(f, "{v}"),
            Self::F64(v) => write!(f, "{v}"),
        }
    }
}

/// A Rust type that maps to one [`ValueType`].
pub trait Scalar: Copy + Into<Value> {
    /// The dictionary type of `Self`.
    const TYPE: ValueType;
    /// The value, if it has this type.
    fn from_value(v: &Value) -> Option<Self>;
}

/// `n` as a `u32`, saturating (counts and indices bounded far below `u32::MAX` by the
/// capacities that hold them; a count that could ever exceed it reads as `u32::MAX`).
pub fn sat_u32(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// A scalar on its way to a [`Value`] in a const context (for generated descriptors that
/// only know the scalar's type as a type, e.g. `ConstValue::<f64>(1.0).value()`).
#[doc(hidden)]
pub struct ConstValue<T>(pub T);

macro_rules! scalar {
    ($($t:ty => $v:ident),* $(,)?) => {$(
        impl ConstValue<$t> {
            /// The value.
            pub const fn value(self) -> Value {
                Value::$v(self.0)
            }
        }
        impl From<$t> for Value {
            #[inline]
            fn from(x: $t) -> Self {
                Value::$v(x)
            }
        }
        impl Scalar for $t {
            const TYPE: ValueType = ValueType::$v;
            fn from_value(v: &Value) -> Option<Self> {
                match v {
                    Value::$v(x) => Some(*x),
                    _ => None,
                }
            }
        }
    )*};
}

scalar!(bool => Bool, u8 => U8, u16 => U16, u32 => U32, u64 => U64, i8 => I8, i16 => I16,
    i32 => I32, i64 => I64, f32 => F32, f64 => F64);

/// Builds a [`Value`] in a const context from a scalar type name and an expression.
#[doc(hidden)]
#[macro_export]
macro_rules! __const_value {
    (bool, $x:expr) => {
        $crate::Value::Bool($x)
    };
    (u8, $x:expr) => {
        $crate::Value::U8($x)
    };
    (u16, $x:expr) => {
        $crate::Value::U16($x)
    };
    (u32, $x:expr) => {
        $crate::Value::U32($x)
    };
    (u64, $x:expr) => {
        $crate::Value::U64($x)
    };
    (i8, $x:expr) => {
        $crate::Value::I8($x)
    };
    (i16, $x:expr) => {
        $crate::Value::I16($x)
    };
    (i32, $x:expr) => {
        $crate::Value::I32($x)
    };
    (i64, $x:expr) => {
        $crate::Value::I64($x)
    };
    (f32, $x:expr) => {
        $crate::Value::F32($x)
    };
    (f64, $x:expr) => {
        $crate::Value::F64($x)
    };
}
#[doc(hidden)]
pub use __const_value;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_checks_type_and_bounds_and_nan() {
        let lo = Value::F64(0.0);
        let hi = Value::F64(1.0);
        assert!(Value::F64(0.5).in_range(&lo, &hi));
        assert!(Value::F64(1.0).in_range(&lo, &hi));
        assert!(!Value::F64(1.5).in_range(&lo, &hi));
        assert!(!Value::F64(f64::NAN).in_range(&lo, &hi));
        assert!(!Value::F32(0.5).in_range(&lo, &hi));
        assert!(Value::U16(3).in_range(&Value::U16(1), &Value::U16(3)));
    }

    #[test]
    fn bits_eq_distinguishes_signed_zero_and_matches_nan() {
        assert!(Value::F64(f64::NAN).bits_eq(&Value::F64(f64::NAN)));
        assert!(!Value::F64(0.0).bits_eq(&Value::F64(-0.0)));
        assert!(Value::U8(3).bits_eq(&Value::U8(3)));
    }

    #[test]
    fn bits_round_trip_every_type() {
        let vals = [
            Value::Bool(true),
            Value::U8(200),
            Value::U16(65535),
            Value::U32(7),
            Value::U64(u64::MAX),
            Value::I8(-128),
            Value::I16(-2),
            Value::I32(i32::MIN),
            Value::I64(-1),
            Value::F32(-0.0),
            Value::F64(f64::NAN),
        ];
        for v in vals {
            assert!(Value::from_bits(v.ty(), v.to_bits()).bits_eq(&v), "{v:?}");
        }
    }
}
