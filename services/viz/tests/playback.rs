//! The replay's playback clock, as Foxglove's controls drive it.

use std::time::{Duration, Instant};

use foxglove::websocket::{PlaybackCommand, PlaybackControlRequest, PlaybackStatus};
use viz::playback::Player;

const S: u64 = 1_000_000_000;

fn request(command: PlaybackCommand, speed: f32, seek_s: Option<u64>) -> PlaybackControlRequest {
    PlaybackControlRequest {
        playback_command: command,
        playback_speed: speed,
        seek_time: seek_s.map(|s| 100 * S + s * S),
        request_id: "r".into(),
    }
}

#[test]
fn it_plays_at_its_speed_pauses_seeks_and_ends() {
    let t0 = Instant::now();
    let at = |s: f64| t0 + Duration::from_secs_f64(s);
    // A recording from 100 s to 110 s, played at twice real time.
    let mut p = Player::new(100 * S, 110 * S, 2.0, t0);
    assert_eq!(p.media_ns(at(1.0)), 102 * S);
    // Paused at 1.5 s (media 103 s): the clock stops there.
    let state = p.apply(&request(PlaybackCommand::Pause, 2.0, None), at(1.5));
    assert_eq!(
        (state.status, state.current_time, state.did_seek),
        (PlaybackStatus::Paused, 103 * S, false)
    );
    assert_eq!(state.request_id.as_deref(), Some("r"));
    assert_eq!(p.media_ns(at(5.0)), 103 * S);
    assert_eq!(p.take_seek(), None);
    // Played again at real time from there.
    p.apply(&request(PlaybackCommand::Play, 1.0, None), at(5.0));
    assert_eq!(p.media_ns(at(6.0)), 104 * S);
    // A seek back: the loop is told once, the clock runs from the seek.
    let state = p.apply(&request(PlaybackCommand::Play, 1.0, Some(1)), at(6.0));
    assert!(state.did_seek);
    assert_eq!(p.take_seek(), Some(101 * S));
    assert_eq!(p.take_seek(), None);
    assert_eq!(p.media_ns(at(7.0)), 102 * S);
    // A seek past the end is held to the end; a nonsense speed is real time.
    p.apply(&request(PlaybackCommand::Play, f32::NAN, Some(50)), at(8.0));
    assert_eq!(p.take_seek(), Some(110 * S));
    assert_eq!(p.speed, 1.0);
    assert_eq!(p.media_ns(at(20.0)), 110 * S, "never past the end");
    let state = p.end(at(20.0));
    assert_eq!(state.status, PlaybackStatus::Ended);
    // Play at the end starts over.
    let state = p.apply(&request(PlaybackCommand::Play, 1.0, None), at(21.0));
    assert_eq!(
        (state.status, state.current_time),
        (PlaybackStatus::Playing, 100 * S)
    );
    assert_eq!(p.take_seek(), Some(100 * S));
}
