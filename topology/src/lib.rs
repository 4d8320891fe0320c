//! Deployments built on the kernel. [`example`] is a small toy deployment: three toy
//! components wired with every kernel service, used as the kernel's living example and
//! in its system tests.

pub mod example;
