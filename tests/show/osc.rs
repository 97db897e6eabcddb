//! Remote control over OSC: real UDP packets on the loopback reach the show
//! through the listener, bad ones are refused and counted, and nothing stops
//! the show or waits on the network.

use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};
use rutsubo::osc::Listener;
use rutsubo::{CaptureMode, Config, Mode, Show, SpawnPolicy};
use std::net::UdpSocket;
use std::time::{Duration, Instant};

fn show() -> Show {
    let mut config = Config::default();
    config.show.spawn = SpawnPolicy::Key;
    config.show.reset_fps = 0.0;
    let demo = Box::new(capture::DemoSource::default());
    Show::new(config, demo, None, CaptureMode::Inline)
}

fn send(to: std::net::SocketAddr, packet: &OscPacket) {
    let bytes = rosc::encoder::encode(packet).unwrap();
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    socket.send_to(&bytes, to).unwrap();
}

fn message(addr: &str, args: Vec<OscType>) -> OscPacket {
    OscPacket::Message(OscMessage {
        addr: addr.into(),
        args,
    })
}

/// Polls (and steps the show) until `done` or two seconds pass.
fn until(
    listener: &mut Listener,
    show: &mut Show,
    frame: &mut u32,
    done: impl Fn(&Listener, &Show) -> bool,
) {
    let start = Instant::now();
    while !done(listener, show) {
        assert!(start.elapsed() < Duration::from_secs(2), "nothing arrived");
        listener.poll(show);
        *frame += 1;
        show.frame(*frame as f64 / 60.0);
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn commands_sent_over_udp_reach_the_show_and_bad_ones_are_refused() {
    let mut show = show();
    let mut listener = Listener::bind("127.0.0.1:0".parse().unwrap()).unwrap();
    let to = listener.local_addr();
    let mut frame = 0;
    // The demo's visitors arrive after a moment: wait for a silhouette.
    while show.silhouette().cells.is_empty() {
        frame += 1;
        show.frame(frame as f64 / 60.0);
    }

    send(
        to,
        &message("/rutsubo/mode", vec![OscType::String("water".into())]),
    );
    until(&mut listener, &mut show, &mut frame, |l, _| l.done >= 1);
    assert_eq!(show.config().show.mode, Mode::Water);

    send(to, &message("/rutsubo/spawn", vec![]));
    until(&mut listener, &mut show, &mut frame, |_, s| s.spawns() >= 1);
    assert!(!show.particles().is_empty());

    send(
        to,
        &message(
            "/rutsubo/set",
            vec![
                OscType::String("show.spawn_interval".into()),
                OscType::Float(2.5),
            ],
        ),
    );
    until(&mut listener, &mut show, &mut frame, |_, s| {
        s.config().show.spawn_interval == 2.5
    });

    send(
        to,
        &message("/rutsubo/style", vec![OscType::String("hexagons".into())]),
    );
    until(&mut listener, &mut show, &mut frame, |_, s| {
        s.config().view.style == render::DrawStyle::Hexagons
    });

    // Pause and clear in one bundle: both happen.
    let bundle = OscPacket::Bundle(OscBundle {
        timetag: OscTime {
            seconds: 0,
            fractional: 1,
        },
        content: vec![
            message("/rutsubo/pause", vec![OscType::Int(1)]),
            message("/rutsubo/clear", vec![]),
        ],
    });
    send(to, &bundle);
    until(&mut listener, &mut show, &mut frame, |_, s| {
        s.paused() && s.particles().is_empty()
    });

    // Garbage, an unknown address, a bad value and an unknown key: refused,
    // counted, the config unchanged, the show running.
    let before = show.config().clone();
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    socket.send_to(b"\xffnot osc at all", to).unwrap();
    send(to, &message("/rutsubo/explode", vec![]));
    send(
        to,
        &message(
            "/rutsubo/set",
            vec![
                OscType::String("show.spawn_interval".into()),
                OscType::Float(-1.0),
            ],
        ),
    );
    send(
        to,
        &message(
            "/rutsubo/set",
            vec![OscType::String("show.nonsense".into()), OscType::Int(3)],
        ),
    );
    send(
        to,
        &message("/rutsubo/style", vec![OscType::String("confetti".into())]),
    );
    until(&mut listener, &mut show, &mut frame, |l, _| l.refused >= 5);
    assert_eq!(show.config(), &before);
    // Resume: the show goes on.
    send(to, &message("/rutsubo/pause", vec![]));
    until(&mut listener, &mut show, &mut frame, |_, s| !s.paused());
}

#[test]
fn polling_never_waits_on_the_network() {
    let mut show = show();
    let mut listener = Listener::bind("127.0.0.1:0".parse().unwrap()).unwrap();
    let start = Instant::now();
    for _ in 0..100 {
        listener.poll(&mut show);
    }
    // A poll that waited for a packet would take the socket's 100 ms
    // timeout (or forever): a hundred take seconds. Not a speed target.
    assert!(
        start.elapsed() < Duration::from_secs(1),
        "{:?}",
        start.elapsed()
    );
}
