//! Declaration macros: a component's commands, events, telemetry channels and parameters are
//! declared once, as enums; the macros derive the descriptors the dictionary lists, the
//! typed decoding of command arguments, and the conversions to [`Value`](crate::Value)s
//! (and, for telemetry, [`TlmValue`](crate::tlm::TlmValue)s).

/// Declares a component's commands: `Variant = LOCAL_OPCODE { arg: Type, ... }`.
///
/// Arguments are any serde types; they travel postcard-encoded. A command whose bytes do
/// not decode as its argument types (or have bytes left over) is a `FORMAT_ERROR`.
///
/// ```
/// kernel::commands! {
///     /// Commands of a toy component.
///     pub enum ToyCmd {
///         /// Sets the gain.
///         SetGain = 0x00 { gain: f64 },
///         /// Resets the state.
///         Reset = 0x01 {},
///     }
/// }
/// use kernel::CommandSet;
/// assert_eq!(ToyCmd::DEFS[0].args[0].name, "gain");
/// ```
#[macro_export]
macro_rules! commands {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident {
            $(
                $(#[doc = $doc:literal])*
                $variant:ident = $op:literal { $($arg:ident : $ty:ty),* $(,)? }
            ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Debug, PartialEq)]
        $vis enum $name {
            $(
                $(#[doc = $doc])*
                $variant { $( #[allow(missing_docs)] $arg: $ty ),* },
            )+
        }

        impl $crate::CommandSet for $name {
            const DEFS: &'static [$crate::CommandDef] = &[
                $($crate::CommandDef {
                    local: $op,
                    name: stringify!($variant),
                    args: &[$($crate::ArgDef { name: stringify!($arg), ty: stringify!($ty) }),*],
                    doc: concat!($($doc),*),
                },)+
            ];

            fn decode(local: u32, args: &[u8]) -> ::core::result::Result<Self, $crate::CmdStatus> {
                $(
                    if local == $op {
                        return match $crate::__private::postcard::take_from_bytes::<($($ty,)*)>(args) {
                            Ok((($($arg,)*), rest)) if rest.is_empty() => Ok(Self::$variant { $($arg),* }),
                            _ => Err($crate::CmdStatus::FormatError),
                        };
                    }
                )+
                Err($crate::CmdStatus::InvalidOpcode)
            }

            fn local(&self) -> u32 {
                match self {
                    $(Self::$variant { .. } => $op,)+
                }
            }

            fn encode_args(&self, buf: &mut [u8]) -> ::core::result::Result<usize, $crate::__private::postcard::Error> {
                match self {
                    $(Self::$variant { $($arg),* } => {
                        Ok($crate::__private::postcard::to_slice(&($($arg,)*), buf)?.len())
                    })+
                }
            }
        }
    };
}

/// Declares a component's events:
/// `Variant = LOCAL_ID { arg: scalar, ... } SEVERITY "format with {} per arg" [throttle N]`.
///
/// ```
/// kernel::events! {
///     /// Events of a toy component.
///     pub enum ToyEvent {
///         /// The gain changed.
///         GainSet = 0x00 { gain: f64 } ActivityHi "gain set to {}",
///         /// Input was out of range.
///         BadInput = 0x01 { value: f64 } WarningLo "bad input {}" throttle 5,
///     }
/// }
/// use kernel::EventSet;
/// assert_eq!(ToyEvent::DEFS[1].throttle, 5);
/// ```
#[macro_export]
macro_rules! events {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident {
            $(
                $(#[doc = $doc:literal])*
                $variant:ident = $id:literal { $($arg:ident : $ty:ty),* $(,)? }
                    $sev:ident $fmt:literal $(throttle $thr:literal)?
            ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq)]
        $vis enum $name {
            $(
                $(#[doc = $doc])*
                $variant { $( #[allow(missing_docs)] $arg: $ty ),* },
            )+
        }

        impl $crate::EventSet for $name {
            const DEFS: &'static [$crate::EventDef] = &[
                $($crate::EventDef {
                    local: $id,
                    name: stringify!($variant),
                    severity: $crate::Severity::$sev,
                    format: $fmt,
                    args: &[$($crate::ArgDef { name: stringify!($arg), ty: stringify!($ty) }),*],
                    throttle: 0 $(+ $thr)?,
                    doc: concat!($($doc),*),
                },)+
            ];

            fn index(&self) -> usize {
                #[allow(dead_code, clippy::enum_variant_names)]
                enum K { $($variant),+ }
                match self {
                    $(Self::$variant { .. } => K::$variant as usize,)+
                }
            }

            fn args(&self) -> $crate::defs::EventArgs {
                #[allow(unused_mut)]
                let mut v = $crate::defs::EventArgs::new();
                match self {
                    $(Self::$variant { $($arg),* } => {
                        $(let _ = v.push($crate::Value::from(*$arg));)*
                    })+
                }
                v
            }
        }
    };
}

/// Declares a component's telemetry channels:
/// `Variant = LOCAL_ID: type [in "unit"] [[on_change]]`.
///
/// The type is any [`TlmData`](crate::tlm::TlmData) written as one token tree: a scalar
/// (`f64`), an array of scalars (`[f64; 7]`), or a struct declared with
/// [`tlm_struct!`](crate::tlm_struct) and in scope by a single name (`Pose`, `Vec3`). A
/// value flattens to at most [`MAX_TLM_SCALARS`](crate::tlm::MAX_TLM_SCALARS) scalars (a
/// compile-time check). `on_change` compares the whole value bit for bit.
///
/// ```
/// use kernel::tlm::Pose;
/// kernel::telemetry! {
///     /// Channels of a toy component.
///     pub enum ToyTlm {
///         /// The output.
///         Output = 0x00: f64 in "N",
///         /// The mode.
///         Mode = 0x01: u8 [on_change],
///         /// Joint positions.
///         Q = 0x02: [f64; 7] in "rad",
///         /// The tip.
///         Tip = 0x03: Pose in "m",
///     }
/// }
/// use kernel::ChannelSet;
/// assert!(ToyTlm::DEFS[1].on_change);
/// assert_eq!(ToyTlm::DEFS[2].ty.scalars(), 7);
/// assert_eq!(ToyTlm::Q([0.5; 7]).value().len(), 7);
/// ```
///
/// A value of more than `MAX_TLM_SCALARS` scalars does not compile:
///
/// ```compile_fail
/// kernel::telemetry! {
///     /// Too big.
///     pub enum BigTlm {
///         /// Seventeen scalars.
///         Big = 0x00: [f64; 17],
///     }
/// }
/// ```
#[macro_export]
macro_rules! telemetry {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident {
            $(
                $(#[doc = $doc:literal])*
                $variant:ident = $id:literal : $ty:tt $(in $unit:literal)? $([$flag:ident])?
            ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq)]
        $vis enum $name {
            $(
                $(#[doc = $doc])*
                $variant($ty),
            )+
        }

        const _: () = {
            $(::core::assert!(
                <$ty as $crate::tlm::TlmData>::TYPE.scalars() <= $crate::tlm::MAX_TLM_SCALARS,
                concat!("telemetry channel ", stringify!($variant),
                    " flattens to more than kernel::tlm::MAX_TLM_SCALARS scalars")
            );)+
        };

        impl $crate::ChannelSet for $name {
            const DEFS: &'static [$crate::ChannelDef] = &[
                $($crate::ChannelDef {
                    local: $id,
                    name: stringify!($variant),
                    ty: <$ty as $crate::tlm::TlmData>::TYPE,
                    unit: $crate::__first!($($unit)? ""),
                    on_change: $crate::__flag!($($flag)?),
                    doc: concat!($($doc),*),
                },)+
            ];

            fn index(&self) -> usize {
                #[allow(dead_code, clippy::enum_variant_names)]
                enum K { $($variant),+ }
                match self {
                    $(Self::$variant(_) => K::$variant as usize,)+
                }
            }

            fn value(&self) -> $crate::tlm::TlmValue {
                match self {
                    $(Self::$variant(v) => $crate::tlm::TlmValue::of(v),)+
                }
            }

            #[inline(always)]
            fn store(&self, dst: &mut $crate::tlm::TlmValue, only_if_changed: bool) -> bool {
                match self {
                    $(Self::$variant(v) => $crate::tlm::TlmData::store(v, dst, only_if_changed),)+
                }
            }
        }
    };
}

/// Declares a component's parameters:
/// `Variant = LOCAL_ID: scalar_type = DEFAULT, range(MIN, MAX) [in "unit"]`.
///
/// Each parameter gets a `PRM_SET` command (local opcode `0x0E00 + index`) that checks the
/// type and range before the component's [`set_param`](crate::Component::set_param) sees it.
///
/// ```
/// kernel::params! {
///     /// Parameters of a toy component.
///     pub enum ToyParam {
///         /// The gain.
///         Gain = 0x00: f64 = 1.0, range(0.0, 10.0),
///     }
/// }
/// use kernel::ParamSet;
/// assert_eq!(ToyParam::DEFS[0].default, kernel::Value::F64(1.0));
/// ```
#[macro_export]
macro_rules! params {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident {
            $(
                $(#[doc = $doc:literal])*
                $variant:ident = $id:literal : $ty:ident = $def:literal, range($min:literal, $max:literal)
                    $(in $unit:literal)?
            ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq)]
        $vis enum $name {
            $(
                $(#[doc = $doc])*
                $variant($ty),
            )+
        }

        impl $crate::ParamSet for $name {
            const DEFS: &'static [$crate::ParamDef] = &[
                $($crate::ParamDef {
                    local: $id,
                    name: stringify!($variant),
                    ty: <$ty as $crate::Scalar>::TYPE,
                    default: { let x: $ty = $def; $crate::value::__const_value!($ty, x) },
                    min: { let x: $ty = $min; $crate::value::__const_value!($ty, x) },
                    max: { let x: $ty = $max; $crate::value::__const_value!($ty, x) },
                    unit: $crate::__first!($($unit)? ""),
                    doc: concat!($($doc),*),
                },)+
            ];

            fn from_value(index: usize, v: &$crate::Value) -> Option<Self> {
                #[allow(dead_code, clippy::enum_variant_names)]
                enum K { $($variant),+ }
                $(
                    if index == K::$variant as usize {
                        return <$ty as $crate::Scalar>::from_value(v).map(Self::$variant);
                    }
                )+
                None
            }
        }
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __flag {
    () => {
        false
    };
    (on_change) => {
        true
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __first {
    ($a:literal $($rest:literal)*) => {
        $a
    };
}
