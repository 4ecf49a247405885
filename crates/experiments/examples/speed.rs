// Temporary profiling aid (not committed).
use std::time::Instant;
fn main() -> anyhow::Result<()> {
    let p = im2path::Predictor::load(None)?;
    let size: usize = std::env::args().nth(1).map_or(200, |s| s.parse().unwrap());
    let opts = im2path::ReadOptions::default();
    let trace = nets::TraceOptions { points: 400, polarity: nets::Polarity::Auto, snap: Some(nets::SnapOptions::default()) };
    let (mut tr, mut te, mut ts) = (0.0, 0.0, 0.0);
    for digit in 0..10u8 {
        for k in 0..6u64 {
            let o = synth::SceneOptions { digit, image_size: size, digit_scale: 1.0, ink: synth::Ink::DarkOnSheet, seed: 500 + k };
            let img = synth::scene(&o)?.image;
            let t = Instant::now();
            let r = p.read(&img, &opts)?;
            let a = t.elapsed().as_secs_f64() * 1e3;
            let t = Instant::now();
            let e = nets::trace_every(p.model(), &img, &trace, &opts.every)?;
            let b = t.elapsed().as_secs_f64() * 1e3;
            let t = Instant::now();
            let s = nets::trace(p.model(), &img, &trace)?;
            let c = t.elapsed().as_secs_f64() * 1e3;
            tr += a;
            te += b;
            ts += c;
            println!(
                "{digit} {k}: read {a:.1} ms ({} digits) every {b:.1} ({} found, {} cands) single {c:.1} logit {:?}",
                r.digits.len(),
                e.digits.len(),
                e.candidates,
                s.digit_logit.map(|z| (z * 10.0).round() / 10.0)
            );
        }
    }
    println!("mean read {:.1} every {:.1} single {:.1}", tr / 60.0, te / 60.0, ts / 60.0);
    Ok(())
}
