//! Evaluation metrics: CDnet 2014 change detection, CLEAR-MOT / IDF1 tracking, counting-line counts.

pub mod cdnet;
pub mod counts;
pub mod mot;
