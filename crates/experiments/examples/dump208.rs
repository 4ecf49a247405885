fn main() -> anyhow::Result<()> {
    let i: usize = std::env::args().nth(1).unwrap().parse()?;
    let recordings = experiments::pen::read(std::path::Path::new("../shared/pen-dev"))?;
    let numbers = synth::numbers::strings(&recordings, synth::pen::WriterPart::Validation, i + 1, 101);
    let photo = synth::numbers::number_photo(&numbers[i], &synth::numbers::NumberOptions { seed: 101 * 1000 + i as u64, ..Default::default() })?;
    let img = &photo.image;
    image::GrayImage::from_fn(img.width as u32, img.height as u32, |x, y| {
        image::Luma([(img.get(x as usize, y as usize).clamp(0.0, 1.0) * 255.0).round() as u8])
    })
    .save(format!("/tmp/photo{i}.png"))?;
    for d in &photo.digits {
        println!("{} {:?}", d.label, d.bbox);
    }
    Ok(())
}
