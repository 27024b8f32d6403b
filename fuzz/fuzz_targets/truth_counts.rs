//! The counting-line truth JSON of `roadwatch eval counts`, scored against nothing and printed.
#![no_main]

use libfuzzer_sys::fuzz_target;
use roadwatch::eval::counts::CountTruth;

fuzz_target!(|data: &[u8]| {
    let Ok(truth) = serde_json::from_slice::<CountTruth>(data) else {
        return;
    };
    let report = truth.evaluate(&[], 5);
    let _ = report.to_table();
    let _ = serde_json::to_string(&report);
});
