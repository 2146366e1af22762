//! The contract between the processes of the seeing-eye stack.
//!
//! Every process exchanges the messages defined here over iceoryx2 shared memory. The rules
//! that make a type safe to put into shared memory, and to read from another process built
//! at another time, are enforced here and nowhere else:
//!
//! - Every message is `#[repr(C)]`, fixed size and [`ZeroCopySend`](iceoryx2::prelude::ZeroCopySend):
//!   no pointers, no `Vec`, no `String`, because another process maps the same bytes at another
//!   address and has no access to our heap. Where a length varies (the lidar scan) a fixed
//!   array carries a count.
//! - Every message has an explicit, versioned iceoryx2 type name (`seeing_eye::LowState.v1`).
//!   iceoryx2 checks only name, size and alignment when a process opens a service, so the
//!   version in the name is what stops a process with an old layout from reading a new one.
//!   Change a layout: bump the version. The `layout_is_frozen` test fails until you do.
//! - Every message starts with a [`Header`]: publisher clock (CLOCK_MONOTONIC, ns), sim time
//!   where it applies, a per-publisher sequence number and the publisher's id. Gaps in the
//!   sequence are how subscribers and the recorder count drops. The header is a field of the
//!   payload (not an iceoryx2 user header) so that a type-erased tool sees one byte block.
//! - Every message's size is checked at compile time, and its [`Schema`] (field names,
//!   element types, offsets, units) is generated from the same field list as the struct.
//! - SI units (m, s, rad, N, N m); body frame x forward, y left, z up; world frame z up.
//! - Joint arrays are in the hardware's order, FR, FL, RR, RL, each hip, thigh, calf
//!   (index = 3 * leg + joint). See [`joints`] for the one conversion to the policy's order.

pub mod schema;

/// Declares a message struct and its schema from one field list.
///
/// Offsets come from `offset_of!` and element types from the fields' Rust types
/// (through [`schema::SchemaType`]), so a schema cannot disagree with its struct. `size` is
/// checked at compile time: it is part of the wire contract.
macro_rules! message {
    (
        $(#[$meta:meta])*
        pub struct $name:ident as $type_name:literal, size = $size:literal {
            $( $(#[$fmeta:meta])* pub $field:ident : $ty:ty => $unit:literal ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
        #[type_name($type_name)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty, )*
        }

        const _: () = assert!(core::mem::size_of::<$name>() == $size, concat!(stringify!($name), " changed size"));

        impl Default for $name {
            fn default() -> Self {
                // SAFETY: every field is a number, a byte array or a struct of those, for which
                // all-zero bytes are a valid value.
                unsafe { core::mem::zeroed() }
            }
        }

        impl $crate::schema::SchemaType for $name {
            const KIND: $crate::schema::FieldKind = $crate::schema::FieldKind::Struct(<$name as $crate::Layout>::SCHEMA);
            const COUNT: usize = 1;
            const IS_ARRAY: bool = false;
        }

        impl $crate::Layout for $name {
            const SCHEMA: &'static $crate::schema::Schema = &$crate::schema::Schema {
                name: stringify!($name),
                type_name: $type_name,
                size: core::mem::size_of::<$name>(),
                align: core::mem::align_of::<$name>(),
                fields: &[$(
                    $crate::schema::Field {
                        name: stringify!($field),
                        kind: <$ty as $crate::schema::SchemaType>::KIND,
                        offset: core::mem::offset_of!($name, $field),
                        count: <$ty as $crate::schema::SchemaType>::COUNT,
                        is_array: <$ty as $crate::schema::SchemaType>::IS_ARRAY,
                        unit: $unit,
                    },
                )*],
            };
        }
    };
}

mod header;
pub mod joints;
mod messages;
pub mod topics;

pub use header::{FixedStr, Header};
pub use messages::*;
pub use schema::Schema;
pub use topics::{Qos, Topic, TopicInfo, WakeUp};

/// A fixed-layout, plain-data type with a schema: a message or a part of one.
pub trait Layout:
    iceoryx2::prelude::ZeroCopySend + Copy + Default + core::fmt::Debug + 'static
{
    const SCHEMA: &'static Schema;

    /// The message's bytes, exactly as they lie in shared memory.
    fn as_bytes(&self) -> &[u8] {
        // SAFETY: Message types are repr(C) plain data; padding bytes are zero because every
        // value starts from `Default` (all-zero) and fields never write padding.
        unsafe {
            core::slice::from_raw_parts(
                (self as *const Self).cast::<u8>(),
                core::mem::size_of::<Self>(),
            )
        }
    }

    /// A message from raw bytes (a recording, a type-erased sample). Fails on a size mismatch.
    fn from_bytes(bytes: &[u8]) -> Result<Self, schema::SchemaError> {
        if bytes.len() != core::mem::size_of::<Self>() {
            return Err(schema::SchemaError::WrongSize {
                schema: Self::SCHEMA.name,
                expected: core::mem::size_of::<Self>(),
                actual: bytes.len(),
            });
        }
        let mut m = Self::default();
        // SAFETY: sizes are equal, and every bit pattern is a valid value of a Message type
        // (numbers and byte arrays only).
        unsafe {
            core::ptr::copy_nonoverlapping(
                bytes.as_ptr(),
                (&mut m as *mut Self).cast::<u8>(),
                bytes.len(),
            );
        }
        Ok(m)
    }
}

/// A message that can travel on a topic: a [`Layout`] that starts with a [`Header`].
pub trait Message: Layout {
    fn header(&self) -> &Header;
    fn header_mut(&mut self) -> &mut Header;
}

/// The one list of message types. Everything that enumerates them is generated from it: the
/// [`Message`] impls (so a type left out cannot travel on a topic at all), [`ALL_SCHEMAS`]
/// (which the layout tests walk) and [`visit_type_name`]. Add a new message here.
#[macro_export]
macro_rules! for_each_message {
    ($then:ident) => {
        $then!(
            LowState,
            LowCmd,
            LidarScan,
            SimTruth,
            BaseVelocity,
            ForceEstimate,
            Pose2D,
            NavGoal,
            VelocityCommand,
            TugEvent,
            CueEvent,
            Health,
            Path2D,
            ParticleCloud,
            OperatorCommand
        );
    };
}

macro_rules! all_schemas {
    ($($t:ty),*) => {
        /// Every message type, for generic tools that look one up by type name.
        pub const ALL_SCHEMAS: &[&Schema] = &[$(<$t as Layout>::SCHEMA),*];
    };
}
for_each_message!(all_schemas);

/// The schema of a message type by its iceoryx2 type name.
pub fn schema_by_type_name(type_name: &str) -> Option<&'static Schema> {
    ALL_SCHEMAS
        .iter()
        .copied()
        .find(|s| s.type_name == type_name)
}

/// Calls back with the Rust type behind a type name, so a generic tool can open a typed
/// service for a topic it discovered at run time.
pub trait MessageVisitor {
    type Output;
    fn visit<M: Message>(self) -> Self::Output;
}

/// Dispatches `visitor` on the message type named `type_name`; `None` for a foreign type.
pub fn visit_type_name<V: MessageVisitor>(type_name: &str, visitor: V) -> Option<V::Output> {
    macro_rules! dispatch {
        ($($t:ty),*) => {
            $( if type_name == <$t as Layout>::SCHEMA.type_name { return Some(visitor.visit::<$t>()); } )*
        };
    }
    for_each_message!(dispatch);
    None
}
