//! Arbitrary bytes into the event-batch decoder: it must never panic, and whatever it
//! accepts must re-encode to exactly the same bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use neuronav_protocol::events::{EventBatchView, encode_event_batch};

fuzz_target!(|data: &[u8]| {
    if let Ok(view) = EventBatchView::parse(data) {
        let events: Vec<_> = view.iter().collect();
        assert_eq!(events.len(), view.len());
        let mut again = Vec::new();
        encode_event_batch(view.header(), &events, &mut again).expect("accepted batch re-encodes");
        assert_eq!(again, data);
    }
});
