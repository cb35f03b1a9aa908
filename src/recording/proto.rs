//! The generated types of the recording schema `foamflow.v1`, from `foamproto`.
pub use foamproto::v1::*;
