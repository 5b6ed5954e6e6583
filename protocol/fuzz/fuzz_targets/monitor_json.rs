//! Arbitrary bytes into every JSON monitoring decoder: it must never panic, and whatever it
//! accepts must survive an encode/decode round trip unchanged.
#![no_main]

use libfuzzer_sys::fuzz_target;
use neuronav_protocol::monitor::{
    GateEstimate, Health, MonitorMessage, Plan, Setpoint, Status, Truth, from_json, to_json,
};

fn check<T: MonitorMessage + PartialEq + std::fmt::Debug>(data: &[u8]) {
    if let Ok(msg) = from_json::<T>(data) {
        let again: T = from_json(&to_json(&msg)).expect("accepted message re-decodes");
        assert_eq!(again, msg);
    }
}

fuzz_target!(|data: &[u8]| {
    check::<Truth>(data);
    check::<GateEstimate>(data);
    check::<Plan>(data);
    check::<Setpoint>(data);
    check::<Health>(data);
    check::<Status>(data);
});
