//! The generated types of the recording schema `foamflow.v1` (see `proto/`).
#![allow(clippy::all, missing_docs)]
include!(concat!(env!("OUT_DIR"), "/foamflow.v1.rs"));
