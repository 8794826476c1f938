//! Renders a demo scene and writes the intensity (tone-mapped), an APS frame's worth of
//! events and the surface classes as PNGs: `cargo run -p predator-camera --example snapshot
//! -- OUT_DIR [X Y YAW]`
//! (the camera pose, metres and radians; default the demo scene's).

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use predator_camera::{CameraParams, DavisSim, Scene, HEIGHT, WIDTH};

fn write_png(path: &Path, gray: &[u8]) -> Result<(), Box<dyn std::error::Error>> {
    let mut enc = png::Encoder::new(
        BufWriter::new(File::create(path)?),
        WIDTH as u32,
        HEIGHT as u32,
    );
    enc.set_color(png::ColorType::Grayscale);
    let mut w = enc.write_header()?;
    // PNG rows go top to bottom; jAER row 0 is the bottom.
    let flipped: Vec<u8> = (0..HEIGHT)
        .rev()
        .flat_map(|y| gray[y * WIDTH..(y + 1) * WIDTH].to_vec())
        .collect();
    w.write_image_data(&flipped)?;
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = Path::new(args.first().map_or(".", |s| s.as_str()));
    let pose: Vec<f64> = args.iter().skip(1).filter_map(|a| a.parse().ok()).collect();
    let mut sim = DavisSim::new(&CameraParams::default())?;
    let mut scene = Scene::demo();
    if let [x, y, yaw] = pose[..] {
        scene.camera.x = x;
        scene.camera.y = y;
        scene.camera.yaw = yaw;
    }
    let mut events = Vec::new();
    let mut truth = None;
    for i in 0..60 {
        if let Some(p) = scene.prey.as_mut() {
            p.y -= 0.001;
        }
        scene.camera.yaw += 0.0005;
        events.clear();
        truth = Some(sim.step(&scene, i * 1000, &mut events)?);
    }
    let img = sim.last_intensity().to_vec();
    let tone: Vec<u8> = img
        .iter()
        .map(|&i| ((i / 1.5).sqrt().min(1.0) * 255.0) as u8)
        .collect();
    write_png(&out.join("intensity.png"), &tone)?;
    let mut ev = vec![128u8; WIDTH * HEIGHT];
    for e in &events {
        ev[e.y as usize * WIDTH + e.x as usize] = if e.on { 255 } else { 0 };
    }
    write_png(&out.join("events.png"), &ev)?;
    println!("{} events in the last ms; truth {:?}", events.len(), truth);
    Ok(())
}
