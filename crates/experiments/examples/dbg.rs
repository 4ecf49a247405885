// Temporary debugging aid (not committed).
use candle_core::{Device, Tensor};
fn main() -> anyhow::Result<()> {
    let m = std::env::var("DBG_MODEL").ok();
    let p = im2path::Predictor::load(m.as_deref().map(std::path::Path::new))?;
    for f in std::env::args().skip(1) {
        let l = im2path::load_image(std::path::Path::new(&f))?;
        let img = &l.gray;
        let cands = nets::every_candidates(img, nets::Polarity::Auto, &nets::EveryOptions::default())?;
        let n = synth::PATCH;
        println!("== {f} {}x{} cands {}", img.width, img.height, cands.len());
        if !cands.is_empty() {
            let st: Vec<f32> = cands.iter().flat_map(|c| c.grid.data.iter().copied()).collect();
            let lg = p.model().verifier.as_ref().unwrap().logits(&Tensor::from_vec(st, (cands.len(), 1, n, n), &Device::Cpu)?)?;
            let mut idx: Vec<usize> = (0..cands.len()).collect();
            idx.sort_by(|&a, &b| lg[b].total_cmp(&lg[a]));
            for &i in idx.iter().take(8) {
                let b = cands[i].found.bbox;
                println!(
                    "  inv {} box [{:.0} {:.0} {:.0} {:.0}] h {:.0} logit {:.2} pieces {}",
                    cands[i].inverted,
                    b[0],
                    b[1],
                    b[2],
                    b[3],
                    b[3] - b[1],
                    lg[i],
                    cands[i].found.pieces
                );
            }
        }
        let r = p.read(img, &im2path::ReadOptions::default())?;
        for d in &r.digits {
            let b = d.traced.found.as_ref().map(|f| f.bbox);
            println!("  READ box {:?} doubtful {} agreement {:?}", b.map(|b| b.map(|v| v.round())), d.traced.doubtful(), d.traced.agreement);
        }
        let s = p.predict(img, &im2path::PredictOptions::default())?;
        println!(
            "  SINGLE box {:?} doubtful {} logit {:?}",
            s.traced.found.as_ref().map(|f| f.bbox.map(|v| v.round())),
            s.traced.doubtful(),
            s.traced.digit_logit
        );
    }
    Ok(())
}
