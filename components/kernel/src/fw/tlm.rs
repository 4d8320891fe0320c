//! Structured telemetry: a channel's value is a scalar, a fixed array of scalars, or a
//! struct of named fields (a joint vector, a 3-vector, a quaternion, a pose: one channel
//! each). Every such value *flattens* to a fixed sequence of scalars (arrays by index,
//! struct fields in declaration order, depth first); a [`TlmValue`] stores that sequence,
//! Copy and without heap, and its [`TlmType`] (in the channel's descriptor and the
//! dictionary) gives its shape and the names of its scalars.
//!
//! Rust types that can be a channel's value implement [`TlmData`]: every [`Scalar`],
//! `[S; N]` for a scalar `S`, the kernel's [`Vec3`], [`Quat`] and [`Pose`], and any struct
//! declared with [`tlm_struct!`](crate::tlm_struct).
//!
//! Column names (for CSV files and plots): a scalar channel `arm.MODE` is one column
//! `arm.MODE`; an array channel `arm.Q` gives `arm.Q[0]` .. `arm.Q[6]`; a struct channel
//! `arm.TIP_POSE` gives `arm.TIP_POSE.p.x` .. `arm.TIP_POSE.q.z` (see [`TlmType::columns`]).

use crate::value::{Scalar, Value, ValueType};
use serde::{Deserialize, Serialize};

/// The most scalars one telemetry value flattens to.
pub const MAX_TLM_SCALARS: usize = 16;

/// The shape of a telemetry channel's value, as the dictionary lists it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TlmType {
    /// One scalar.
    Scalar(ValueType),
    /// A fixed array of scalars.
    Array {
        /// The element type.
        elem: ValueType,
        /// The number of elements.
        len: usize,
    },
    /// A struct with named fields (each a scalar, an array or a struct).
    Struct {
        /// The struct's Rust name.
        name: &'static str,
        /// Its fields, in declaration (and flattening) order.
        fields: &'static [FieldDef],
    },
}

/// A named field of a struct telemetry type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct FieldDef {
    /// The field's name.
    pub name: &'static str,
    /// The field's type.
    pub ty: &'static TlmType,
}

const fn fields_scalars(fields: &[FieldDef]) -> usize {
    match fields {
        [] => 0,
        [first, rest @ ..] => first.ty.scalars() + fields_scalars(rest),
    }
}

impl TlmType {
    /// The number of scalars a value of this type flattens to.
    pub const fn scalars(&self) -> usize {
        match *self {
            Self::Scalar(_) => 1,
            Self::Array { len, .. } => len,
            Self::Struct { fields, .. } => fields_scalars(fields),
        }
    }

    /// True for a one-scalar channel.
    pub const fn is_scalar(&self) -> bool {
        matches!(self, Self::Scalar(_))
    }

    /// The type of the `i`-th flattened scalar.
    pub fn scalar_type(&self, i: usize) -> Option<ValueType> {
        match *self {
            Self::Scalar(t) => (i == 0).then_some(t),
            Self::Array { elem, len } => (i < len).then_some(elem),
            Self::Struct { fields, .. } => {
                let mut i = i;
                for f in fields {
                    let n = f.ty.scalars();
                    if i < n {
                        return f.ty.scalar_type(i);
                    }
                    i -= n;
                }
                None
            }
        }
    }

    /// True when `v` has this shape: as many scalars, each of the right type.
    pub fn matches(&self, v: &TlmValue) -> bool {
        v.len() == self.scalars()
            && v.iter()
                .enumerate()
                .all(|(i, x)| self.scalar_type(i) == Some(x.ty()))
    }
}

#[cfg(feature = "std")]
impl TlmType {
    /// The names of the flattened scalars of a channel called `name`, in flattening
    /// order: `name` for a scalar, `name[i]` for an array's elements, `name.field` for a
    /// struct's fields (recursively: `name.p.x`).
    pub fn columns(&self, name: &str) -> Vec<String> {
        let mut out = Vec::with_capacity(self.scalars());
        self.push_columns(name, &mut out);
        out
    }

    fn push_columns(&self, name: &str, out: &mut Vec<String>) {
        match *self {
            Self::Scalar(_) => out.push(name.to_string()),
            Self::Array { len, .. } => out.extend((0..len).map(|i| format!("{name}[{i}]"))),
            Self::Struct { fields, .. } => {
                for f in fields {
                    f.ty.push_columns(&format!("{name}.{}", f.name), out);
                }
            }
        }
    }

    /// The index among the flattened scalars of column `column` of a channel called
    /// `name` (`column == name` for a scalar channel).
    pub fn column_index(&self, name: &str, column: &str) -> Option<usize> {
        if !column.starts_with(name) {
            return None;
        }
        self.columns(name).iter().position(|c| c == column)
    }

    /// The type as structured JSON (the dictionary's schema): a scalar is its name
    /// (`"f64"`); an array is `{"kind":"array","elem":"f64","len":7}`; a struct is
    /// `{"kind":"struct","name":"Vec3","fields":[{"name":"x","ty":"f64"}, ...]}`, each
    /// field's `ty` itself a type.
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::json;
        match *self {
            Self::Scalar(t) => json!(t.name()),
            Self::Array { elem, len } => json!({"kind": "array", "elem": elem.name(), "len": len}),
            Self::Struct { name, fields } => json!({
                "kind": "struct",
                "name": name,
                "fields": fields
                    .iter()
                    .map(|f| json!({"name": f.name, "ty": f.ty.to_json()}))
                    .collect::<Vec<_>>(),
            }),
        }
    }
}

impl core::fmt::Display for TlmType {
    /// The type as Rust writes it: `f64`, `[f64; 7]`, `Pose`.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::Scalar(t) => f.write_str(t.name()),
            Self::Array { elem, len } => write!(f, "[{}; {len}]", elem.name()),
            Self::Struct { name, .. } => f.write_str(name),
        }
    }
}

/// A telemetry value: the scalars it flattens to, in order (one for a scalar channel).
/// Fixed-size and Copy; on the wire (postcard) it is a sequence of [`Value`]s, so a packet
/// decodes without the channel's type and the dictionary names and shapes its scalars.
#[derive(Clone, Copy)]
pub struct TlmValue {
    len: u8,
    tys: [ValueType; MAX_TLM_SCALARS],
    bits: [u64; MAX_TLM_SCALARS],
}

impl Default for TlmValue {
    fn default() -> Self {
        Self::new()
    }
}

impl TlmValue {
    /// A value with no scalars (the content of a slot never written).
    pub const fn new() -> Self {
        Self {
            len: 0,
            tys: [ValueType::U8; MAX_TLM_SCALARS],
            bits: [0; MAX_TLM_SCALARS],
        }
    }

    /// A one-scalar value.
    pub fn scalar(v: Value) -> Self {
        let mut t = Self::new();
        t.push(v);
        t
    }

    /// The flattened value of `x`.
    pub fn of<T: TlmData>(x: &T) -> Self {
        let mut t = Self::new();
        x.store(&mut t, false);
        t
    }

    /// The number of scalars.
    pub const fn len(&self) -> usize {
        self.len as usize
    }

    /// True when there are no scalars.
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Removes every scalar.
    #[inline]
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Appends a scalar; false (and nothing appended) when already full.
    #[inline]
    pub fn push(&mut self, v: Value) -> bool {
        let i = self.len();
        match (self.tys.get_mut(i), self.bits.get_mut(i)) {
            (Some(t), Some(b)) => {
                *t = v.ty();
                *b = v.to_bits();
                self.len += 1;
                true
            }
            _ => false,
        }
    }

    /// The scalars' types and bits (see [`Value::to_bits`]), for the packet codec.
    #[inline(always)]
    pub(crate) fn raw(&self) -> (&[ValueType], &[u64]) {
        let n = self.len();
        (
            self.tys.get(..n).unwrap_or(&[]),
            self.bits.get(..n).unwrap_or(&[]),
        )
    }

    /// Appends a scalar given as its type and bits (see [`Value::from_bits`]); false when
    /// already full.
    #[inline(always)]
    pub(crate) fn push_raw(&mut self, ty: ValueType, bits: u64) -> bool {
        let i = self.len();
        match (self.tys.get_mut(i), self.bits.get_mut(i)) {
            (Some(t), Some(b)) => {
                *t = ty;
                *b = bits;
                self.len += 1;
                true
            }
            _ => false,
        }
    }

    /// The `i`-th scalar.
    #[inline]
    pub fn get(&self, i: usize) -> Option<Value> {
        if i >= self.len() {
            return None;
        }
        let (t, b) = (self.tys.get(i)?, self.bits.get(i)?);
        Some(Value::from_bits(*t, *b))
    }

    /// The scalars, in flattening order.
    pub fn iter(&self) -> impl Iterator<Item = Value> + '_ {
        (0..self.len()).filter_map(|i| self.get(i))
    }

    /// The value of a scalar channel (None unless there is exactly one scalar).
    pub fn as_scalar(&self) -> Option<Value> {
        if self.len == 1 { self.get(0) } else { None }
    }

    /// The value as `T` (None if the scalars do not have `T`'s shape).
    pub fn to<T: TlmData>(&self) -> Option<T> {
        let mut it = self.iter();
        let x = T::from_scalars(&mut || it.next())?;
        it.next().is_none().then_some(x)
    }

    /// Bitwise equality (so an update-on-change channel sees NaN to NaN as no change, and
    /// 0.0 to -0.0 as a change).
    pub fn bits_eq(&self, o: &TlmValue) -> bool {
        let n = self.len();
        self.len == o.len
            && self.tys.get(..n) == o.tys.get(..n)
            && self.bits.get(..n) == o.bits.get(..n)
    }

    /// True when scalar `i` is `v`, bit for bit.
    #[inline]
    fn bits_eq_at(&self, i: usize, v: &Value) -> bool {
        i < self.len() && self.tys.get(i) == Some(&v.ty()) && self.bits.get(i) == Some(&v.to_bits())
    }
}

impl From<Value> for TlmValue {
    fn from(v: Value) -> Self {
        Self::scalar(v)
    }
}

impl PartialEq for TlmValue {
    /// Scalar by scalar, as [`Value`]'s `==` (NaN is not equal to itself).
    fn eq(&self, o: &Self) -> bool {
        self.len == o.len && self.iter().zip(o.iter()).all(|(a, b)| a == b)
    }
}

impl PartialEq<Value> for TlmValue {
    /// True for a one-scalar value equal to `o`.
    fn eq(&self, o: &Value) -> bool {
        self.as_scalar().is_some_and(|v| v == *o)
    }
}

impl core::fmt::Debug for TlmValue {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.as_scalar() {
            Some(v) => write!(f, "{v:?}"),
            None => f.debug_list().entries(self.iter()).finish(),
        }
    }
}

impl core::fmt::Display for TlmValue {
    /// A scalar as itself; several as `[a, b, c]`.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if let Some(v) = self.as_scalar() {
            return write!(f, "{v}");
        }
        f.write_str("[")?;
        for (i, v) in self.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{v}")?;
        }
        f.write_str("]")
    }
}

impl Serialize for TlmValue {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeSeq;
        let mut seq = s.serialize_seq(Some(self.len()))?;
        for v in self.iter() {
            seq.serialize_element(&v)?;
        }
        seq.end()
    }
}

impl<'de> Deserialize<'de> for TlmValue {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = TlmValue;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                write!(f, "at most {MAX_TLM_SCALARS} scalar values")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut a: A,
            ) -> Result<TlmValue, A::Error> {
                let mut t = TlmValue::new();
                while let Some(v) = a.next_element::<Value>()? {
                    if !t.push(v) {
                        return Err(serde::de::Error::invalid_length(MAX_TLM_SCALARS + 1, &self));
                    }
                }
                Ok(t)
            }
        }
        d.deserialize_seq(V)
    }
}

/// A Rust type that can be a telemetry channel's value.
///
/// Implemented for every [`Scalar`], for `[S; N]` with `S` a scalar, and by
/// [`tlm_struct!`](crate::tlm_struct) for structs of such types.
pub trait TlmData: Copy {
    /// Its shape, as listed in the dictionary.
    const TYPE: TlmType;

    /// Calls `f` with each scalar, in flattening order.
    fn for_each_scalar(&self, f: &mut impl FnMut(Value));

    /// Rebuilds a value from its scalars in flattening order (`next` yields them); None if
    /// one is missing or has another type.
    fn from_scalars(next: &mut impl FnMut() -> Option<Value>) -> Option<Self>;

    /// Writes the value into `dst` and returns true; when `only_if_changed` and `dst`
    /// already holds it bit for bit, leaves `dst` as it is and returns false.
    fn store(&self, dst: &mut TlmValue, only_if_changed: bool) -> bool {
        if only_if_changed && dst.len() == Self::TYPE.scalars() {
            let mut i = 0;
            let mut same = true;
            self.for_each_scalar(&mut |v| {
                same = same && dst.bits_eq_at(i, &v);
                i += 1;
            });
            if same {
                return false;
            }
        }
        dst.clear();
        self.for_each_scalar(&mut |v| {
            dst.push(v);
        });
        true
    }
}

macro_rules! scalar_data {
    ($($t:ty => $bits:expr),* $(,)?) => {$(
        impl TlmData for $t {
            const TYPE: TlmType = TlmType::Scalar(<$t as Scalar>::TYPE);

            #[inline]
            fn for_each_scalar(&self, f: &mut impl FnMut(Value)) {
                f(Value::from(*self));
            }

            fn from_scalars(next: &mut impl FnMut() -> Option<Value>) -> Option<Self> {
                <$t as Scalar>::from_value(&next()?)
            }

            /// A scalar's write: its type and bits straight into the first place (the
            /// same bits as [`Value::to_bits`]), no [`Value`] in between.
            #[inline(always)]
            fn store(&self, dst: &mut TlmValue, only_if_changed: bool) -> bool {
                let bits = ($bits)(*self);
                let ty = <$t as Scalar>::TYPE;
                if only_if_changed && dst.len == 1 && dst.tys[0] == ty && dst.bits[0] == bits {
                    return false;
                }
                dst.len = 1;
                dst.tys[0] = ty;
                dst.bits[0] = bits;
                true
            }
        }
    )*};
}

scalar_data!(
    bool => |x: bool| u64::from(x),
    u8 => |x: u8| u64::from(x),
    u16 => |x: u16| u64::from(x),
    u32 => |x: u32| u64::from(x),
    u64 => |x: u64| x,
    i8 => |x: i8| i64::from(x) as u64,
    i16 => |x: i16| i64::from(x) as u64,
    i32 => |x: i32| i64::from(x) as u64,
    i64 => |x: i64| x as u64,
    f32 => |x: f32| u64::from(x.to_bits()),
    f64 => |x: f64| x.to_bits(),
);

impl<S: Scalar + Default, const N: usize> TlmData for [S; N] {
    const TYPE: TlmType = TlmType::Array {
        elem: S::TYPE,
        len: N,
    };

    #[inline]
    fn for_each_scalar(&self, f: &mut impl FnMut(Value)) {
        for x in self {
            f((*x).into());
        }
    }

    fn from_scalars(next: &mut impl FnMut() -> Option<Value>) -> Option<Self> {
        let mut out = [S::default(); N];
        for x in &mut out {
            *x = S::from_value(&next()?)?;
        }
        Some(out)
    }
}

/// Declares a struct that can be a telemetry channel's value: its fields are scalars,
/// arrays of scalars or other such structs. Flattened in field order; in the dictionary
/// as `{"kind":"struct","name":...,"fields":[...]}`. The struct gets `Clone`, `Copy`,
/// `Debug` and `PartialEq`; add more derives as attributes.
///
/// ```
/// kernel::tlm_struct! {
///     /// A wrench.
///     #[derive(Default)]
///     pub struct Wrench {
///         /// Force (N).
///         pub f: kernel::tlm::Vec3,
///         /// Moment (N m).
///         pub m: kernel::tlm::Vec3,
///     }
/// }
/// use kernel::tlm::{TlmData, TlmValue};
/// assert_eq!(Wrench::TYPE.scalars(), 6);
/// assert_eq!(Wrench::TYPE.columns("ft.WRENCH")[3], "ft.WRENCH.m.x");
/// let w = Wrench { f: kernel::tlm::Vec3::new(1.0, 2.0, 3.0), ..Wrench::default() };
/// assert_eq!(TlmValue::of(&w).to::<Wrench>(), Some(w));
/// ```
#[macro_export]
macro_rules! tlm_struct {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            $(
                $(#[$fmeta:meta])*
                $fvis:vis $field:ident : $fty:ty
            ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq)]
        $vis struct $name {
            $(
                $(#[$fmeta])*
                $fvis $field: $fty,
            )+
        }

        impl $crate::tlm::TlmData for $name {
            const TYPE: $crate::tlm::TlmType = $crate::tlm::TlmType::Struct {
                name: stringify!($name),
                fields: &[$($crate::tlm::FieldDef {
                    name: stringify!($field),
                    ty: &<$fty as $crate::tlm::TlmData>::TYPE,
                }),+],
            };

            #[inline]
            fn for_each_scalar(&self, f: &mut impl FnMut($crate::Value)) {
                $( <$fty as $crate::tlm::TlmData>::for_each_scalar(&self.$field, f); )+
            }

            fn from_scalars(
                next: &mut impl FnMut() -> ::core::option::Option<$crate::Value>,
            ) -> ::core::option::Option<Self> {
                ::core::option::Option::Some(Self {
                    $( $field: <$fty as $crate::tlm::TlmData>::from_scalars(next)?, )+
                })
            }
        }

        const _: () = ::core::assert!(
            <$name as $crate::tlm::TlmData>::TYPE.scalars() <= $crate::tlm::MAX_TLM_SCALARS,
            "a telemetry struct flattens to at most kernel::tlm::MAX_TLM_SCALARS scalars"
        );
    };
}

crate::tlm_struct! {
    /// A 3-vector (a position, a direction, a force).
    #[derive(Default)]
    pub struct Vec3 {
        /// x component.
        pub x: f64,
        /// y component.
        pub y: f64,
        /// z component.
        pub z: f64,
    }
}

crate::tlm_struct! {
    /// A unit quaternion (scalar first), an orientation.
    pub struct Quat {
        /// Scalar part.
        pub w: f64,
        /// x of the vector part.
        pub x: f64,
        /// y of the vector part.
        pub y: f64,
        /// z of the vector part.
        pub z: f64,
    }
}

crate::tlm_struct! {
    /// A pose: position `p` and orientation `q` (the frame's rotation from its parent),
    /// seven scalars flattened as `p.x p.y p.z q.w q.x q.y q.z`.
    #[derive(Default)]
    pub struct Pose {
        /// Position.
        pub p: Vec3,
        /// Orientation.
        pub q: Quat,
    }
}

impl Vec3 {
    /// A vector from its components.
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Self { x, y, z }
    }
}

impl From<[f64; 3]> for Vec3 {
    fn from([x, y, z]: [f64; 3]) -> Self {
        Self { x, y, z }
    }
}

impl Quat {
    /// The identity rotation.
    pub const IDENTITY: Quat = Quat::new(1.0, 0.0, 0.0, 0.0);

    /// A quaternion from its components (scalar first).
    pub const fn new(w: f64, x: f64, y: f64, z: f64) -> Self {
        Self { w, x, y, z }
    }
}

impl Default for Quat {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Pose {
    /// A pose from its position and orientation.
    pub const fn new(p: Vec3, q: Quat) -> Self {
        Self { p, q }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_and_flattening_agree() {
        assert_eq!(<[f64; 7]>::TYPE.scalars(), 7);
        assert_eq!(Pose::TYPE.scalars(), 7);
        assert_eq!(Pose::TYPE.scalar_type(6), Some(ValueType::F64));
        assert_eq!(Pose::TYPE.scalar_type(7), None);
        let p = Pose::new(Vec3::new(1.0, 2.0, 3.0), Quat::new(0.5, -0.5, 0.25, -0.25));
        let v = TlmValue::of(&p);
        assert!(Pose::TYPE.matches(&v));
        assert!(!Vec3::TYPE.matches(&v));
        let want = [1.0, 2.0, 3.0, 0.5, -0.5, 0.25, -0.25];
        assert_eq!(v.iter().map(|x| x.as_f64()).collect::<Vec<_>>(), want);
        assert_eq!(v.to::<Pose>(), Some(p));
        assert_eq!(v.to::<Vec3>(), None, "too many scalars");
        assert_eq!(v.to::<[f64; 8]>(), None, "too few scalars");
        assert_eq!(v.to::<[f64; 7]>(), Some(want));
        assert_eq!(
            Pose::TYPE.columns("a.P"),
            [
                "a.P.p.x", "a.P.p.y", "a.P.p.z", "a.P.q.w", "a.P.q.x", "a.P.q.y", "a.P.q.z"
            ]
        );
        assert_eq!(<[u64; 2]>::TYPE.columns("rg.M"), ["rg.M[0]", "rg.M[1]"]);
        assert_eq!(<f64 as TlmData>::TYPE.columns("x.Y"), ["x.Y"]);
        assert_eq!(Pose::TYPE.column_index("a.P", "a.P.q.w"), Some(3));
        assert_eq!(Pose::TYPE.column_index("a.P", "a.P.q.v"), None);
        assert_eq!(Pose::TYPE.to_string(), "Pose");
        assert_eq!(<[f64; 7]>::TYPE.to_string(), "[f64; 7]");
    }

    #[test]
    fn store_compares_bitwise() {
        let mut slot = TlmValue::new();
        assert!([1.0f64, f64::NAN].store(&mut slot, true));
        assert!(
            !([1.0f64, f64::NAN].store(&mut slot, true)),
            "NaN to NaN: no change"
        );
        assert!([1.0f64, -0.0].store(&mut slot, true));
        assert!(
            [1.0f64, 0.0].store(&mut slot, true),
            "-0.0 to 0.0 is a change"
        );
        assert!(
            [1.0f64, 0.0].store(&mut slot, false),
            "always written when asked"
        );
        let mut s = TlmValue::new();
        assert!(2.5f64.store(&mut s, true));
        assert!(!2.5f64.store(&mut s, true));
        assert!(2.5f32.store(&mut s, true), "another type is a change");
        assert_eq!(s, Value::F32(2.5));
        assert!(
            Vec3::new(1.0, 2.0, 3.0).store(&mut s, true),
            "another shape"
        );
        assert_eq!(s.len(), 3);
    }

    #[test]
    fn a_scalar_store_keeps_the_bits_of_its_value() {
        fn check<T: TlmData + Scalar>(x: T) {
            let mut direct = TlmValue::new();
            assert!(x.store(&mut direct, false));
            let via_value = TlmValue::scalar(x.into());
            assert!(direct.bits_eq(&via_value), "{direct:?} vs {via_value:?}");
            let back: Option<Value> = direct.to::<T>().map(Into::into);
            assert!(back.is_some_and(|v| v.bits_eq(&x.into())), "{back:?}");
        }
        check(true);
        check(200u8);
        check(65535u16);
        check(u32::MAX);
        check(u64::MAX);
        check(-1i8);
        check(i16::MIN);
        check(-7i32);
        check(i64::MIN);
        check(-0.0f32);
        check(f64::NAN);
    }

    #[test]
    fn mixed_struct_round_trips_through_postcard() {
        crate::tlm_struct! {
            struct Mixed { a: u8, b: [i16; 2], c: bool, d: f32, e: u64 }
        }
        let m = Mixed {
            a: 7,
            b: [-3, 300],
            c: true,
            d: -1.5,
            e: u64::MAX,
        };
        let v = TlmValue::of(&m);
        let mut buf = [0u8; 128];
        let bytes = postcard::to_slice(&v, &mut buf).unwrap();
        let back: TlmValue = postcard::from_bytes(bytes).unwrap();
        assert!(back.bits_eq(&v));
        assert_eq!(back.to::<Mixed>(), Some(m));
        assert!(Mixed::TYPE.matches(&back));
    }

    #[test]
    fn too_many_scalars_do_not_decode() {
        let vals: Vec<Value> = (0..=MAX_TLM_SCALARS as u8).map(Value::U8).collect();
        let bytes = postcard::to_allocvec(&vals).unwrap();
        assert!(postcard::from_bytes::<TlmValue>(&bytes).is_err());
        let ok = postcard::to_allocvec(&vals[..MAX_TLM_SCALARS]).unwrap();
        assert_eq!(
            postcard::from_bytes::<TlmValue>(&ok).unwrap().len(),
            MAX_TLM_SCALARS
        );
    }
}
