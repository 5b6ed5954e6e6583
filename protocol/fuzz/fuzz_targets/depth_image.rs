//! Arbitrary bytes into the depth-image decoder: it must never panic, and whatever it
//! accepts must re-encode to exactly the same bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use neuronav_protocol::depth::{DepthImageView, encode_depth_image};

fuzz_target!(|data: &[u8]| {
    if let Ok(view) = DepthImageView::parse(data) {
        let mut values = Vec::new();
        view.copy_to(&mut values);
        assert_eq!(values.len(), view.header().pixel_count());
        let mut again = Vec::new();
        encode_depth_image(view.header(), &values, &mut again).expect("accepted image re-encodes");
        assert_eq!(again, data);
    }
});
