//! `evagen render`: frames under a banner with the step counter and the env's colour legend.

use std::process::Command;

/// UAV-MEC's first frame (480 × 480) gets a two-line banner (title and one legend line, 38 px)
/// holding the UAV swatch's colour; GridWorld's narrower frame wraps its legend onto a second
/// line, so its banner is taller.
#[test]
fn frames_carry_a_banner_with_the_legend() {
    let dir = std::env::temp_dir().join(format!("evagen-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let render = |env: &str| {
        let out = dir.join(format!("{}.png", env.replace('/', "_")));
        let run = Command::new(env!("CARGO_BIN_EXE_evagen"))
            .args(["render", env, "--policy", "scripted", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
        image::open(&out).unwrap().to_rgb8()
    };
    let uav = render("urban/base");
    assert_eq!(uav.dimensions(), (480, 480 + 38));
    let in_banner = |img: &image::RgbImage, rgb: [u8; 3], height: u32| {
        (0..height).any(|y| (0..img.width()).any(|x| img.get_pixel(x, y).0 == rgb))
    };
    assert!(in_banner(&uav, [30, 60, 170], 38), "the UAV swatch");
    let grid = render("pass/TCB");
    let banner = grid.height() - 360;
    assert_eq!(banner, 17 * 3 + 4, "title and two legend lines");
    assert!(in_banner(&grid, [230, 170, 20], banner), "the coin swatch on the wrapped line");
    std::fs::remove_dir_all(dir).unwrap();
}
