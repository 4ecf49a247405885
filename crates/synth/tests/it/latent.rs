//! A sample's latent (`synth::smnist_latent`): the random numbers behind its path, replayed.

use synth::{Array, DatasetKind, Error, GenOptions, smnist_latent, smnist_latent_len, smnist_path};

/// The latent of every sample of a generated set makes its stored path (to the f32 it is
/// stored in) and its image again, bit for bit; nudging one number makes another path.
#[test]
fn a_samples_latent_draws_its_stored_path_and_image_again() {
    let opts = GenOptions { per_digit: 2, ..GenOptions::new(DatasetKind::Smnist) };
    let ds = synth::generate(&opts, &|_| {}).unwrap();
    let images = ds.u8(Array::Images).unwrap();
    let digits = ds.u8(Array::Digit).unwrap();
    for i in 0..ds.len() {
        let u = smnist_latent(ds.manifest.seed, i, digits[i]).unwrap();
        assert_eq!(u.len(), smnist_latent_len(digits[i]).unwrap());
        assert!(u.iter().all(|x| (0.0..1.0).contains(x)));
        let path = smnist_path(digits[i], &u).unwrap();
        // The dataset stores its paths as f32.
        assert_eq!(path.points.map(|v| v as f32 as f64), ds.path(i).unwrap(), "sample {i}");
        let image: Vec<u8> = synth::smnist_image(&path.points).iter().map(|&b| b as u8).collect();
        assert_eq!(&image[..], &images[i * 1600..(i + 1) * 1600], "sample {i}");
        let mut nudged = u.clone();
        nudged[0] = (nudged[0] + 0.25) % 1.0;
        assert_ne!(smnist_path(digits[i], &nudged).unwrap().points, path.points, "sample {i}");
    }
}

#[test]
fn a_latent_of_the_wrong_length_or_range_is_refused() {
    let n = smnist_latent_len(8).unwrap();
    assert!(matches!(smnist_path(8, &vec![0.5; n - 1]), Err(Error::Options(_))));
    assert!(matches!(smnist_path(8, &vec![0.5; n + 1]), Err(Error::Options(_))));
    let mut u = vec![0.5; n];
    u[3] = 1.0;
    assert!(matches!(smnist_path(8, &u), Err(Error::Options(_))));
    assert!(matches!(smnist_latent_len(10), Err(Error::Options(_))));
}
