//! foamreplay: turns a foamflow MCAP recording (schema `foamflow.v1`, see `proto/` and the
//! `foamproto` crate) into something a person looks at (the rerun viewer) or a table a paper uses
//! (statistics, the averaged continuum fields). It reads only the recording, never the simulator.

pub mod chart;
pub mod colormap;
pub mod colouring;
pub mod field;
pub mod figure;
pub mod font;
pub mod geometry;
pub mod histogram;
pub mod layers;
pub use foamstats::number;
pub mod raster;
pub mod series;
pub mod shot;
pub use foamstats::stationarity;
pub mod stats;
pub mod tensor;
pub mod view;
