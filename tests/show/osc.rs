//! Remote control over OSC: real UDP packets on the loopback reach the show
//! through the listener, bad ones are refused and counted, and nothing stops
//! the show or waits on the network.

use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};
use rutsubo::io::osc::Listener;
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

/// Every OSC message that reached `socket` so far, as (address, arguments).
fn received(socket: &UdpSocket) -> Vec<(String, Vec<OscType>)> {
    let mut buf = [0u8; 1536];
    let mut out = Vec::new();
    while let Ok(n) = socket.recv(&mut buf) {
        match rosc::decoder::decode_udp(&buf[..n]).unwrap().1 {
            OscPacket::Message(m) => out.push((m.addr, m.args)),
            other => panic!("a bundle was sent: {other:?}"),
        }
    }
    out
}

#[test]
fn the_shows_events_go_out_over_udp_to_a_show_controller() {
    use rutsubo::io::driver::{Clock, Driver};
    use rutsubo::io::osc::Publisher;
    let controller = UdpSocket::bind("127.0.0.1:0").unwrap();
    controller.set_nonblocking(true).unwrap();
    let publisher = Publisher::connect(controller.local_addr().unwrap()).unwrap();
    let mut driver = Driver::new(Clock::Fixed { rate: 60.0 }).with_osc_out(Some(publisher));
    let mut show = show();
    let mut got = Vec::new();
    // 5 s of show time at 60 fps: a spawn (Space) at 2 s, a clear (C) at 4 s.
    for frame in 0..300 {
        match frame {
            120 => show.request_spawn(),
            240 => show.request_clear(),
            _ => {}
        }
        driver.step(&mut show).unwrap();
        got.extend(received(&controller));
    }
    // What was still in flight: waited for until every message sent has
    // come (the loopback loses none), not for a set time.
    let out = driver.osc_out().unwrap();
    let start = Instant::now();
    while got.len() < out.sent as usize && start.elapsed() < Duration::from_secs(10) {
        got.extend(received(&controller));
        std::thread::yield_now();
    }
    assert_eq!(out.dropped, 0);
    assert_eq!(out.sent as usize, got.len(), "{got:?}");
    let at = |addr: &str| got.iter().filter(|(a, _)| a == addr).collect::<Vec<_>>();
    // fps and particles once a second of show time: at 0, 1, 2, 3 and 4 s.
    assert_eq!(at("/rutsubo/fps").len(), 5, "{got:?}");
    let counts: Vec<i32> = at("/rutsubo/particles")
        .iter()
        .map(|(_, args)| match args[..] {
            [OscType::Int(n)] => n,
            _ => panic!("/rutsubo/particles {args:?}"),
        })
        .collect();
    assert_eq!(counts.len(), 5);
    let spawned = at("/rutsubo/spawned");
    assert_eq!(spawned.len(), 1, "{got:?}");
    let [OscType::Int(after_spawn)] = spawned[0].1[..] else {
        panic!("/rutsubo/spawned {:?}", spawned[0].1);
    };
    assert!(after_spawn > 100, "a body of {after_spawn} particles");
    // The report at 3 s counts the body; the one at 4 s comes after the clear.
    assert_eq!((counts[0], counts[3], counts[4]), (0, after_spawn, 0));
    assert_eq!(
        at("/rutsubo/cleared"),
        [&(
            "/rutsubo/cleared".to_string(),
            vec![OscType::String("key".into())]
        )]
    );
    assert!(at("/rutsubo/reset").is_empty(), "{got:?}");
}

#[test]
fn a_reset_is_told_apart_from_a_clear() {
    use rutsubo::io::osc::events;
    use rutsubo::show::frame::FramePanic;
    use rutsubo::show::view::FrameStats;
    let addrs = |stats: &FrameStats, panic: Option<&FramePanic>, report| {
        events(stats, panic, report)
            .into_iter()
            .map(|m| format!("{} {:?}", m.addr, m.args))
            .collect::<Vec<_>>()
    };
    let low = FrameStats {
        cleared: Some("low frame rate"),
        spawned: true,
        particles: 4000,
        ..FrameStats::default()
    };
    assert_eq!(
        addrs(&low, None, false),
        [
            r#"/rutsubo/reset [String("low frame rate")]"#,
            "/rutsubo/spawned [Int(4000)]"
        ]
    );
    let cap = FrameStats {
        cleared: Some("particle cap"),
        fps: 58.5,
        ..FrameStats::default()
    };
    assert_eq!(
        addrs(&cap, None, true),
        [
            r#"/rutsubo/cleared [String("particle cap")]"#,
            "/rutsubo/fps [Float(58.5)]",
            "/rutsubo/particles [Int(0)]"
        ]
    );
    // After a caught panic the stats are the last good frame's: only the
    // reset is told.
    let panic = FramePanic {
        message: "index out of bounds".into(),
    };
    assert_eq!(
        addrs(&low, Some(&panic), false),
        [r#"/rutsubo/reset [String("panic")]"#]
    );
}
