//! Writes demo frames as PNG: `cargo run -p capture --example demo_frame -- OUT_DIR t1 t2 ...`

fn main() {
    let mut args = std::env::args().skip(1);
    let dir = std::path::PathBuf::from(args.next().expect("output folder"));
    std::fs::create_dir_all(&dir).expect("create output folder");
    let demo = capture::DemoSource::default();
    for t in args {
        let f = demo.render(t.parse().expect("time in seconds"));
        let path = dir.join(format!("demo_{t}.png"));
        image::RgbImage::from_raw(f.width, f.height, f.rgb)
            .expect("frame size")
            .save(&path)
            .expect("write PNG");
        println!("{}", path.display());
    }
}
