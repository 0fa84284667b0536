#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]

pub mod cores;
pub mod cpu;
pub mod rigid;
pub mod scenes;
pub mod sets;
