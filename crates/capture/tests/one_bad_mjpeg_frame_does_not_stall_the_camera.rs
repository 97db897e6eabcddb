//! One bad MJPEG frame made the camera thread sleep a second (and the show
//! lose 30 frames): every error backed off. Now only device errors back off
//! and reopen; a frame that does not decode is followed by the next at once.

use capture::{CaptureError, retry_after};

#[test]
fn a_frame_that_does_not_decode_is_retried_at_once() {
    // The error a corrupt MJPEG buffer gives, straight from the decoder.
    let bad =
        capture::decode::mjpeg_to_rgb(&[0xff, 0xd8, b'n', b'o', b't']).expect_err("corrupt MJPEG");
    assert!(matches!(bad, CaptureError::BadFrame(_)), "{bad:?}");
    assert_eq!(retry_after(&bad), None);
}

#[test]
fn a_device_error_waits_and_reopens() {
    let gone = CaptureError::Camera("device disconnected".into());
    assert_eq!(retry_after(&gone), Some(std::time::Duration::from_secs(1)));
}
