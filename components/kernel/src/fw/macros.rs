//! Declaration macros: a component's commands, events, telemetry channels and parameters are
//! declared once, as enums; the macros derive the descriptors the dictionary lists, the
//! typed decoding of command arguments, and the conversions to [`Value`](crate::Value)s
//! (and, for telemetry, [`TlmValue`](crate::tlm::TlmValue)s).

/// Declares a component's commands: `Variant = LOCAL_OPCODE { arg: Type, ... }`.
///
/// Arguments are any serde types; they travel postcard-encoded. A command whose bytes do
/// not decode as its argument types (or have bytes left over) is a `FORMAT_ERROR`. A scalar
/// argument may declare its valid range and unit, `name: f64 [MIN, MAX, "unit"]`: the
/// generated decoding refuses a value outside it (or NaN) with `VALIDATION_ERROR` and the
/// kernel's `COMMAND_ARG_INVALID` event naming the argument's position, before the handler
/// runs; the dictionary lists the range.
///
/// ```
/// kernel::commands! {
///     /// Commands of a toy component.
///     pub enum ToyCmd {
///         /// Sets the gain.
///         SetGain = 0x00 { gain: f64 [0.0, 10.0, "V/V"] },
///         /// Resets the state.
///         Reset = 0x01 {},
///     }
/// }
/// use kernel::CommandSet;
/// assert_eq!(ToyCmd::DEFS[0].args[0].name, "gain");
/// assert_eq!(ToyCmd::DEFS[0].args[0].unit, "V/V");
/// let mut buf = [0u8; 16];
/// let too_big = kernel::__private::postcard::to_slice(&(11.0f64,), &mut buf).unwrap();
/// assert_eq!(ToyCmd::decode(0, too_big).unwrap_err().arg, Some(0));
/// ```
#[macro_export]
macro_rules! commands {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident {
            $(
                $(#[doc = $doc:literal])*
                $variant:ident = $op:literal {
                    $($arg:ident : $ty:ty $([$min:literal, $max:literal $(, $unit:literal)?])?),* $(,)?
                }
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
                    args: &[$($crate::ArgDef {
                        name: stringify!($arg),
                        ty: stringify!($ty),
                        range: $crate::__arg_range!($ty $(, $min, $max)?),
                        unit: $crate::__first!($($($unit)?)? ""),
                    }),*],
                    doc: concat!($($doc),*),
                },)+
            ];

            #[allow(unused_mut, unused_assignments, unused_variables)]
            fn decode(local: u32, args: &[u8]) -> ::core::result::Result<Self, $crate::defs::ArgError> {
                $(
                    if local == $op {
                        return match $crate::__private::postcard::take_from_bytes::<($($ty,)*)>(args) {
                            Ok((($($arg,)*), rest)) if rest.is_empty() => {
                                let mut i: u8 = 0;
                                $(
                                    if !$crate::__arg_in_range!($arg, $ty $(, $min, $max)?) {
                                        return Err($crate::defs::ArgError {
                                            status: $crate::CmdStatus::ValidationError,
                                            arg: Some(i),
                                        });
                                    }
                                    i += 1;
                                )*
                                Ok(Self::$variant { $($arg),* })
                            }
                            _ => Err($crate::defs::ArgError::status($crate::CmdStatus::FormatError)),
                        };
                    }
                )+
                Err($crate::defs::ArgError::status($crate::CmdStatus::InvalidOpcode))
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

#[doc(hidden)]
#[macro_export]
macro_rules! __arg_range {
    ($ty:ty) => {
        None
    };
    ($ty:ty, $min:literal, $max:literal) => {
        Some((
            $crate::value::ConstValue::<$ty>($min).value(),
            $crate::value::ConstValue::<$ty>($max).value(),
        ))
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __arg_in_range {
    ($arg:ident, $ty:ty) => {
        true
    };
    ($arg:ident, $ty:ty, $min:literal, $max:literal) => {{
        let (lo, hi): ($ty, $ty) = ($min, $max);
        // NaN compares false both ways: refused.
        $arg >= lo && $arg <= hi
    }};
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
            type Throttles = [u16; $crate::__count!($($variant)+)];
            const THROTTLES: Self::Throttles = [0; $crate::__count!($($variant)+)];
            const DEFS: &'static [$crate::EventDef] = &[
                $($crate::EventDef {
                    local: $id,
                    name: stringify!($variant),
                    severity: $crate::Severity::$sev,
                    format: $fmt,
                    args: &[$($crate::ArgDef::new(stringify!($arg), stringify!($ty))),*],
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

            #[allow(unused_variables, unused_mut)]
            fn decode(index: usize, args: &[$crate::Value]) -> ::core::option::Option<Self> {
                #[allow(dead_code, clippy::enum_variant_names)]
                enum K { $($variant),+ }
                $(
                    if index == K::$variant as usize {
                        let mut it = args.iter();
                        let e = Self::$variant {
                            $($arg: <$ty as $crate::Scalar>::from_value(it.next()?)?,)*
                        };
                        return if it.next().is_none() { ::core::option::Option::Some(e) } else { ::core::option::Option::None };
                    }
                )+
                ::core::option::Option::None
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
            type Slots = [$crate::TlmSlot; $crate::__count!($($variant)+)];
            const SLOTS: Self::Slots = [$crate::TlmSlot::new(0); $crate::__count!($($variant)+)];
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

#[doc(hidden)]
#[macro_export]
macro_rules! __count {
    () => { 0usize };
    ($head:ident $($rest:ident)*) => { 1usize + $crate::__count!($($rest)*) };
}

/// Declares a component's ports, once: its rate-group entry points, its input ports
/// (kind, type, array size; sources and queue depth), and its output ports (type, array
/// size), generating the output enum and the [`Ports`](crate::ports::Ports) descriptors the
/// topology checks the wiring against. Each input's declaration is checked against the
/// component: a sync or guarded input must be a method
/// `fn NAME(&mut self, &mut Ctx<'_, Self>, PortNum, &TYPE)`, an async input a field
/// `NAME: AsyncPort<TYPE, DEPTH>`; a mismatch does not compile.
///
/// Inputs: `KIND NAME: TYPE [SIZE] FLAGS`, with KIND `sync`, `guarded` or `async`, and
/// flags `optional` (a port number may stay unconnected), `many` (any number of
/// sources), `depth(N)` (async inputs, first flag: the queue's depth). Without a flag, each
/// port number needs exactly one connection. `sched [...]` lists the entry points a rate
/// group may run (`schedule`, and any phase method `fn(&mut self, &mut Ctx<'_, Self>)`).
///
/// ```
/// use kernel::{Component, ComponentKind, Ctx, NoChannels, NoCommands, NoEvents, NoParams, PortNum};
/// use kernel::component::AsyncPort;
/// pub struct Toy { pub pings: AsyncPort<u32, 4> }
/// impl Toy {
///     pub fn on_value(&mut self, _ctx: &mut Ctx<'_, Self>, _port: PortNum, _v: &f64) {}
/// }
/// kernel::ports! {
///     impl Toy {
///         sched [schedule],
///         inputs {
///             /// A value to use.
///             sync on_value: f64 [2] optional,
///             /// Health pings.
///             async pings: u32 [1] depth(4),
///         }
///         /// Output ports of the toy.
///         #[derive(Clone, Copy, Debug, PartialEq)]
///         outputs ToyOut {
///             /// The result.
///             Result: f64 [1],
///         }
///     }
/// }
/// impl Component for Toy {
///     const KIND: ComponentKind = ComponentKind::Queued;
///     type Out = ToyOut;
///     type Cmd = NoCommands;
///     type Event = NoEvents;
///     type Tlm = NoChannels;
///     type Param = NoParams;
/// }
/// use kernel::ports::Ports;
/// assert_eq!(Toy::INPUTS[0].size, 2);
/// assert_eq!(Toy::INPUTS[1].depth, 4);
/// assert_eq!(Toy::OUTPUTS[0].name, "Result");
/// ```
#[macro_export]
macro_rules! ports {
    (impl < $($g:ident : $b:path),* $(,)? > $comp:ty { $($body:tt)* }) => {
        $crate::ports!(@impl [$($g: $b),*] $comp { $($body)* });
    };
    (impl $comp:ty { $($body:tt)* }) => {
        $crate::ports!(@impl [] $comp { $($body)* });
    };
    (
        @impl [$($g:ident : $b:path),*] $comp:ty {
            sched [$($sched:ident),* $(,)?],
            inputs {
                $(
                    $(#[doc = $idoc:literal])*
                    $ikind:ident $iname:ident : $ity:ty [$isize:expr] $($iflag:ident $(($ival:expr))?)*
                ),* $(,)?
            }
            $(#[$ometa:meta])*
            outputs $outname:ident {
                $(
                    $(#[doc = $odoc:literal])*
                    $oname:ident : $oty:ty [$osize:expr]
                ),* $(,)?
            }
        }
    ) => {
        $(#[$ometa])*
        pub enum $outname {
            $(
                $(#[doc = $odoc])*
                $oname($crate::PortNum, $oty),
            )*
        }

        // Accessors named like the ports, through which the topology's generated routing
        // reads a message (they work where the enum can only be named through a generic
        // component's associated type).
        #[allow(non_snake_case, dead_code)]
        impl $outname {
            $(
                #[doc(hidden)]
                #[inline(always)]
                pub fn $oname(&self) -> ::core::option::Option<($crate::PortNum, &$oty)> {
                    #[allow(unreachable_patterns)]
                    match self {
                        Self::$oname(n, v) => ::core::option::Option::Some((*n, v)),
                        _ => ::core::option::Option::None,
                    }
                }
            )*
        }

        impl<$($g: $b),*> $crate::ports::Ports for $comp {
            const SCHED: &'static [&'static str] = &[$(stringify!($sched)),*];
            const INPUTS: &'static [$crate::ports::InputDef] = &[
                $({
                    #[allow(unused_mut)]
                    let mut d = $crate::ports::InputDef::new(
                        stringify!($iname),
                        $crate::__input_kind!($ikind),
                        stringify!($ity),
                        $isize,
                        concat!($($idoc),*),
                    );
                    $( $crate::__input_flag!(d, $iflag $(($ival))?); )*
                    d
                },)*
            ];
            const OUTPUTS: &'static [$crate::ports::OutputDef] = &[
                $($crate::ports::OutputDef {
                    name: stringify!($oname),
                    ty: stringify!($oty),
                    size: $osize,
                    doc: concat!($($odoc),*),
                },)*
            ];
        }

        // The declarations match the component's handlers, queues and entry points.
        const _: () = {
            #[allow(dead_code, unused_variables, clippy::type_complexity)]
            fn __check_ports<$($g: $b),*>(c: &$comp) {
                $( $crate::__sched_check!($comp, $sched); )*
                $( $crate::__input_check!(c, $comp, $ikind $iname $ity; $($iflag $(($ival))?)*); )*
            }
        };
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __input_kind {
    (sync) => {
        $crate::ports::InputKind::Sync
    };
    (guarded) => {
        $crate::ports::InputKind::Guarded
    };
    (async) => {
        $crate::ports::InputKind::Async
    };
    ($other:ident) => {
        compile_error!(concat!(
            "ports: `",
            stringify!($other),
            "` is not an input kind (sync, guarded, async)"
        ))
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __input_flag {
    ($d:ident, optional) => {
        $d.sources = $crate::ports::Sources::Optional
    };
    ($d:ident, many) => {
        $d.sources = $crate::ports::Sources::Many
    };
    ($d:ident, depth($n:expr)) => {
        $d.depth = $n
    };
    ($d:ident, $other:ident $(($v:expr))?) => {
        compile_error!(concat!(
            "ports: `",
            stringify!($other),
            "` is not an input flag (optional, many, depth(N))"
        ))
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __input_check {
    ($c:ident, $comp:ty, async $name:ident $ty:ty; depth($n:expr) $($rest:tt)*) => {
        let _: &$crate::component::AsyncPort<$ty, $n> = &$c.$name;
    };
    ($c:ident, $comp:ty, async $name:ident $ty:ty; $($rest:tt)*) => {
        compile_error!(concat!(
            "ports: async input `",
            stringify!($name),
            "` needs `depth(N)` as its first flag"
        ));
    };
    ($c:ident, $comp:ty, $kind:ident $name:ident $ty:ty; $($rest:tt)*) => {
        let _: fn(&mut $comp, &mut $crate::Ctx<'_, $comp>, $crate::PortNum, &$ty) = <$comp>::$name;
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __sched_check {
    ($comp:ty, schedule) => {
        let _: fn(&mut $comp, &mut $crate::Ctx<'_, $comp>) = <$comp as $crate::Component>::schedule;
    };
    ($comp:ty, $phase:ident) => {
        let _: fn(&mut $comp, &mut $crate::Ctx<'_, $comp>) = <$comp>::$phase;
    };
}
