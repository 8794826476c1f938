//! The fast kernels agree with the reference forward pass on every shape and every path.

use predator_inferencer::{reference, Arch, ConvSpec, FcSpec, InferError, Inferencer, Isa, Model};

use crate::common::frame;

/// Absolute tolerance on each probability (probabilities lie in `0..=1`, so this is also the
/// relative tolerance of the largest).
const TOLERANCE: f32 = 1e-5;

fn conv(out_channels: usize, kernel: usize, padding: usize) -> ConvSpec {
    ConvSpec {
        out_channels,
        kernel,
        padding,
    }
}

fn fc(out: &[usize]) -> Vec<FcSpec> {
    out.iter()
        .map(|&out_features| FcSpec { out_features })
        .collect()
}

/// Every architecture the agreement tests cover.
fn shapes() -> Vec<(&'static str, Arch)> {
    vec![
        ("pred18 36", Arch::pred18(36)),
        ("pred18 54 (odd 27 map)", Arch::pred18(54)),
        ("pred18 72", Arch::pred18(72)),
        (
            "three convs 3x3, 7 and 13 channels",
            Arch {
                input_side: 36,
                conv: vec![conv(7, 3, 1), conv(13, 3, 1), conv(6, 3, 0)],
                fc: fc(&[33, 10]),
            },
        ),
        (
            "even kernel 4, odd conv side 51",
            Arch {
                input_side: 54,
                conv: vec![conv(4, 4, 0), conv(9, 4, 1)],
                fc: fc(&[10]),
            },
        ),
        (
            "kernel 1, one channel, three FCs",
            Arch {
                input_side: 36,
                conv: vec![conv(1, 1, 0)],
                fc: fc(&[17, 5, 4]),
            },
        ),
        (
            "wide 7x7 kernels, 32 channels",
            Arch {
                input_side: 72,
                conv: vec![conv(32, 7, 3), conv(11, 5, 2), conv(5, 3, 1)],
                fc: fc(&[64, 10]),
            },
        ),
        (
            // Winograd planes without the spare column (see plan.rs): the second block's 36
            // tiles in whole vectors; the third's last tile has four pool windows, some
            // outputs past its odd conv side (11), and is computed directly.
            "compact planes, tail tile of four windows, odd conv side 11",
            Arch {
                input_side: 54,
                conv: vec![conv(6, 7, 0), conv(8, 3, 0), conv(12, 3, 1)],
                fc: fc(&[10]),
            },
        ),
        (
            // Both blocks compact with one tail tile: the one-channel block too, and a 5x5 one
            // on an odd conv side (17).
            "compact planes, one channel and 5x5, odd conv side 17",
            Arch {
                input_side: 36,
                conv: vec![conv(10, 3, 0), conv(20, 5, 2)],
                fc: fc(&[10]),
            },
        ),
        (
            "FC 260: more outputs than one pass keeps in registers",
            Arch {
                input_side: 36,
                conv: vec![conv(6, 5, 2)],
                fc: fc(&[260, 10]),
            },
        ),
    ]
}

fn check(name: &str, arch: &Arch, isa: Isa, seed: u64) {
    let model = Model::random(arch, seed).expect("valid architecture");
    let mut fast = Inferencer::with_isa(&model, isa).expect("available");
    let mut out = vec![0.0; arch.outputs()];
    for k in 0..4 {
        let mut input = frame(arch.inputs(), seed * 10 + k);
        if k == 3 {
            // Mostly zeros, as a DVS histogram of a quiet scene: the kernels skip zero inputs.
            for (i, v) in input.iter_mut().enumerate() {
                if i % 7 != 0 {
                    *v = 0.0;
                }
            }
        }
        let want = reference::forward(&model, &input).expect("reference");
        fast.infer_slice(&input, &mut out).expect("fast");
        for (n, (&got, &want)) in out.iter().zip(&want).enumerate() {
            assert!(
                (got - want).abs() <= TOLERANCE,
                "{name} on {isa}, frame {k}, output {n}: {got} against the reference's {want}"
            );
        }
        let top = want.iter().copied().fold(0.0, f32::max);
        assert!(
            top < 0.999,
            "{name}: the random network saturates ({top}), the check is weak"
        );
    }
}

#[test]
fn every_available_path_agrees_with_the_reference_on_every_shape() {
    let isas = Isa::available();
    eprintln!("paths on this CPU: {isas:?}");
    assert!(isas.contains(&Isa::Portable));
    for (seed, (name, arch)) in shapes().iter().enumerate() {
        arch.validate().expect("valid test architecture");
        for &isa in &isas {
            check(name, arch, isa, seed as u64 + 1);
        }
    }
}

#[test]
fn repeated_frames_give_identical_outputs_with_no_state_carried_over() {
    let model = Model::random(&Arch::pred18(36), 3).expect("model");
    for isa in Isa::available() {
        let mut fast = Inferencer::with_isa(&model, isa).expect("available");
        let (a, b) = (frame(1296, 1), frame(1296, 2));
        let (mut first, mut again) = ([0.0f32; 10], [0.0f32; 10]);
        fast.infer(&a, &mut first).expect("infer");
        fast.infer(&b, &mut again).expect("infer");
        fast.infer(&a, &mut again).expect("infer");
        assert_eq!(first, again, "{isa}");
    }
}

#[test]
fn wrong_input_and_output_lengths_are_errors() {
    let model = Model::random(&Arch::pred18(36), 3).expect("model");
    let mut fast = Inferencer::new(&model);
    let mut out = [0.0f32; 10];
    assert_eq!(
        fast.infer(&[0.0; 100], &mut out),
        Err(InferError::InputLength {
            expected: 1296,
            found: 100
        })
    );
    let mut short = [0.0f32; 4];
    assert_eq!(
        fast.infer(&[0.0; 1296], &mut short),
        Err(InferError::OutputLength {
            expected: 10,
            found: 4
        })
    );
}

#[test]
fn a_path_this_cpu_lacks_is_refused() {
    let model = Model::random(&Arch::pred18(36), 3).expect("model");
    for isa in [Isa::Avx512, Isa::Avx2] {
        if !isa.is_available() {
            assert!(Inferencer::with_isa(&model, isa).is_err());
        }
    }
    assert_eq!(Isa::available().last(), Some(&Isa::Portable));
}
