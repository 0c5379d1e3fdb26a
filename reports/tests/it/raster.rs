//! Tests of the software rasteriser. Expected values come from the documented fit (shapes span
//! 90% of the image's limiting dimension, centred) worked out by hand, not from the renderer.

use image::{Rgb, RgbImage};
use reports::raster::{render, save_png, tile, Colour, Shape, Vec3, View};

const WHITE: Rgb<u8> = Rgb([255, 255, 255]);

/// Looking down -z with +y up: world x is image right, world y is image up.
const FRONT: View = View {
    forward: [0.0, 0.0, -1.0],
    up: [0.0, 1.0, 0.0],
};

/// An axis-aligned rectangle [x0, x1] x [y0, y1] at height z, as two triangles.
fn rect(x0: f64, y0: f64, x1: f64, y1: f64, z: f64) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    (
        vec![[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]],
        vec![[0, 1, 2], [0, 2, 3]],
    )
}

fn non_white(img: &RgbImage) -> usize {
    img.pixels().filter(|p| **p != WHITE).count()
}

fn assert_fraction(img: &RgbImage, expected_px: f64) {
    let total = (img.width() * img.height()) as f64;
    let got = non_white(img) as f64;
    assert!(
        (got - expected_px).abs() <= 0.01 * total,
        "{}x{}: {got} non-white pixels, expected {expected_px}",
        img.width(),
        img.height()
    );
}

#[test]
fn unit_square_fills_expected_fraction() {
    let (v, f) = rect(0.0, 0.0, 1.0, 1.0, 0.0);
    let shape = Shape {
        vertices: &v,
        faces: &f,
        colour: Colour::Uniform([200, 60, 40]),
    };
    // Wide image: height limits, the square is 0.9 * 120 = 108 px on a side.
    let img = render(&[shape], FRONT, 160, 120);
    assert_eq!(img.dimensions(), (160, 120));
    assert_fraction(&img, 108.0 * 108.0);
    // Centred: the square spans x 26..134, y 6..114.
    assert_eq!(*img.get_pixel(24, 60), WHITE);
    assert_ne!(*img.get_pixel(27, 60), WHITE);
    assert_ne!(*img.get_pixel(132, 60), WHITE);
    assert_eq!(*img.get_pixel(135, 60), WHITE);
    assert_eq!(*img.get_pixel(80, 4), WHITE);
    assert_ne!(*img.get_pixel(80, 7), WHITE);

    // Tall image: width limits, 0.9 * 80 = 72 px.
    let shape = Shape {
        vertices: &v,
        faces: &f,
        colour: Colour::Uniform([200, 60, 40]),
    };
    let img = render(&[shape], FRONT, 80, 150);
    assert_fraction(&img, 72.0 * 72.0);
}

#[test]
fn aspect_ratio_is_kept() {
    // A 2 x 1 rectangle in a square image: width limits (0.9 * 100 / 2 = 45 px per unit),
    // so it covers 90 x 45 px, not a stretched 90 x 90.
    let (v, f) = rect(-1.0, 3.0, 1.0, 4.0, 0.0);
    let shape = Shape {
        vertices: &v,
        faces: &f,
        colour: Colour::Uniform([0, 0, 0]),
    };
    let img = render(&[shape], FRONT, 100, 100);
    assert_fraction(&img, 90.0 * 45.0);
    // Centred: rows 0..27 and 73..100 are blank, the middle row is filled from 5 to 95.
    assert!((0..100).all(|x| *img.get_pixel(x, 20) == WHITE));
    assert!((0..100).all(|x| *img.get_pixel(x, 80) == WHITE));
    assert!((6..94).all(|x| *img.get_pixel(x, 50) != WHITE));
    assert_eq!(*img.get_pixel(3, 50), WHITE);
    assert_eq!(*img.get_pixel(96, 50), WHITE);
}

fn hue(p: &Rgb<u8>) -> usize {
    let c = p.0;
    (0..3).max_by_key(|&k| c[k]).unwrap()
}

#[test]
fn nearer_square_occludes_farther() {
    // Camera looks along -z, so larger z is nearer.
    let (far_v, far_f) = rect(-1.0, -1.0, 1.0, 1.0, 0.0);
    let (near_v, near_f) = rect(-0.5, -0.5, 0.5, 0.5, 1.0);
    let far = || Shape {
        vertices: &far_v,
        faces: &far_f,
        colour: Colour::Uniform([220, 20, 20]),
    };
    let near = || Shape {
        vertices: &near_v,
        faces: &near_f,
        colour: Colour::Uniform([20, 20, 220]),
    };
    // Either draw order: the depth test, not the order, decides.
    for shapes in [[far(), near()], [near(), far()]] {
        let img = render(&shapes, FRONT, 100, 100);
        assert_eq!(hue(img.get_pixel(50, 50)), 2, "centre should be blue");
        // Outside the near square the far one shows.
        assert_eq!(hue(img.get_pixel(10, 50)), 0, "edge should be red");
    }
    // Seen from behind (+z), the z=0 square is nearer and hides the small one.
    let back = View {
        forward: [0.0, 0.0, 1.0],
        up: [0.0, 1.0, 0.0],
    };
    let img = render(&[near(), far()], back, 100, 100);
    assert_eq!(hue(img.get_pixel(50, 50)), 0);
}

#[test]
fn view_orientation_right_and_up() {
    let (red_v, f) = rect(-1.0, -1.0, -0.2, 0.0, 0.0); // lower left
    let (blue_v, _) = rect(0.2, 0.2, 1.0, 1.0, 0.0); // upper right
    let shapes = [
        Shape {
            vertices: &red_v,
            faces: &f,
            colour: Colour::Uniform([230, 0, 0]),
        },
        Shape {
            vertices: &blue_v,
            faces: &f,
            colour: Colour::Uniform([0, 0, 230]),
        },
    ];
    let img = render(&shapes, FRONT, 100, 100);
    assert_eq!(hue(img.get_pixel(20, 80)), 0, "red lower left");
    assert_eq!(hue(img.get_pixel(80, 20)), 2, "blue upper right");
    assert_eq!(*img.get_pixel(80, 80), WHITE);
    // From behind, left and right swap, up stays.
    let back = View {
        forward: [0.0, 0.0, 1.0],
        up: [0.0, 1.0, 0.0],
    };
    let img = render(&shapes, back, 100, 100);
    assert_eq!(hue(img.get_pixel(80, 80)), 0, "red lower right");
    assert_eq!(hue(img.get_pixel(20, 20)), 2, "blue upper left");
}

#[test]
fn per_vertex_colours_interpolate() {
    let v = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let f = [[0, 1, 2]];
    let c = [[255, 0, 0], [0, 255, 0], [0, 0, 255]];
    let shape = Shape {
        vertices: &v,
        faces: &f,
        colour: Colour::PerVertex(&c),
    };
    let img = render(&[shape], FRONT, 200, 200);
    // Bounds [0,1]^2 centred, 180 px per unit: centroid (1/3, 1/3) lands at
    // x = 100 + (1/3 - 1/2) * 180 = 70, y = 100 - (1/3 - 1/2) * 180 = 130.
    let p = img.get_pixel(70, 130).0.map(f64::from);
    let sum: f64 = p.iter().sum();
    assert!(sum > 0.25 * 255.0, "too dark: {p:?}");
    for (k, ch) in p.iter().enumerate() {
        assert!(
            (ch / sum - 1.0 / 3.0).abs() < 0.03,
            "channel {k} share {} at centroid: {p:?}",
            ch / sum
        );
    }
    // Near the red vertex (0,0) -> pixel (10, 190), red dominates.
    let near_red = img.get_pixel(14, 185).0;
    assert!(near_red[0] > 2 * near_red[1] && near_red[0] > 2 * near_red[2]);
}

#[test]
fn shading_is_two_sided() {
    let (v, f) = rect(0.0, 0.0, 1.0, 1.0, 0.0);
    let flipped: Vec<[u32; 3]> = f.iter().map(|t| [t[0], t[2], t[1]]).collect();
    let a = render(
        &[Shape {
            vertices: &v,
            faces: &f,
            colour: Colour::Uniform([100, 150, 200]),
        }],
        FRONT,
        64,
        48,
    );
    let b = render(
        &[Shape {
            vertices: &v,
            faces: &flipped,
            colour: Colour::Uniform([100, 150, 200]),
        }],
        FRONT,
        64,
        48,
    );
    assert_eq!(a.as_raw(), b.as_raw());
    assert!(non_white(&a) > 0);
}

#[test]
fn bad_faces_and_empty_input_give_white() {
    let v = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [2.0, 0.0, 0.0],
    ];
    let f = [
        [0, 0, 1],  // repeated vertex
        [0, 1, 3],  // collinear
        [0, 1, 99], // out of range
        [0, 1, 2],  // fine, but its colour is missing below
    ];
    let c = [[0, 0, 0], [0, 0, 0]];
    let shape = Shape {
        vertices: &v,
        faces: &f,
        colour: Colour::PerVertex(&c),
    };
    let img = render(&[shape], FRONT, 40, 30);
    assert!(img.pixels().all(|p| *p == WHITE));

    let img = render(&[], FRONT, 40, 30);
    assert_eq!(img.dimensions(), (40, 30));
    assert!(img.pixels().all(|p| *p == WHITE));

    let nothing = Shape {
        vertices: &[],
        faces: &[],
        colour: Colour::Uniform([0, 0, 0]),
    };
    assert!(render(&[nothing], FRONT, 5, 5)
        .pixels()
        .all(|p| *p == WHITE));

    // A degenerate view draws nothing rather than panicking; `up` along `forward` still draws.
    let (v, f) = rect(0.0, 0.0, 1.0, 1.0, 0.0);
    let sq = || Shape {
        vertices: &v,
        faces: &f,
        colour: Colour::Uniform([0, 0, 0]),
    };
    let zero = View {
        forward: [0.0; 3],
        up: [0.0, 1.0, 0.0],
    };
    assert!(render(&[sq()], zero, 8, 8).pixels().all(|p| *p == WHITE));
    let parallel = View {
        forward: [0.0, 0.0, -1.0],
        up: [0.0, 0.0, 1.0],
    };
    assert!(non_white(&render(&[sq()], parallel, 8, 8)) > 0);
}

#[test]
fn render_is_deterministic_and_png_round_trips() {
    // A small irregular mesh: a tetrahedron with per-vertex colours, oblique view.
    let v = [
        [0.0, 0.0, 0.0],
        [1.0, 0.1, 0.0],
        [0.3, 0.9, 0.2],
        [0.4, 0.3, 0.8],
    ];
    let f = [[0, 1, 2], [0, 1, 3], [1, 2, 3], [0, 2, 3]];
    let c = [[255, 200, 0], [0, 120, 255], [30, 200, 30], [200, 0, 200]];
    let view = View {
        forward: [-0.4, -0.3, -1.0],
        up: [0.1, 1.0, 0.0],
    };
    let draw = || {
        render(
            &[Shape {
                vertices: &v,
                faces: &f,
                colour: Colour::PerVertex(&c),
            }],
            view,
            73,
            51,
        )
    };
    let a = draw();
    let b = draw();
    assert_eq!(a.as_raw(), b.as_raw());
    assert!(non_white(&a) > 100);

    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("raster_round_trip.png");
    save_png(&a, &path).unwrap();
    let back = image::open(&path).unwrap().to_rgb8();
    assert_eq!(back.dimensions(), (73, 51));
    assert_eq!(back.as_raw(), a.as_raw());
    std::fs::remove_file(&path).ok();

    let bad = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("no_such_dir_for_raster")
        .join("x.png");
    let err = save_png(&a, &bad).unwrap_err();
    assert!(err.to_string().contains("no_such_dir_for_raster"), "{err}");
}

#[test]
fn tile_lays_out_grid_with_padding() {
    let colours = [[255, 0, 0], [0, 255, 0], [0, 0, 255]];
    let imgs: Vec<RgbImage> = colours
        .iter()
        .map(|&c| RgbImage::from_pixel(10, 10, Rgb(c)))
        .collect();
    let t = tile(&imgs, 2);
    // Two columns, two rows: 10 + 8 + 10 each way.
    assert_eq!(t.dimensions(), (28, 28));
    assert_eq!(t.get_pixel(0, 0).0, colours[0]);
    assert_eq!(t.get_pixel(18, 9).0, colours[1]);
    assert_eq!(t.get_pixel(5, 18).0, colours[2]);
    assert_eq!(*t.get_pixel(13, 5), WHITE); // padding
    assert_eq!(*t.get_pixel(22, 22), WHITE); // empty fourth cell

    assert_eq!(tile(&imgs, 5).dimensions(), (10 * 3 + 8 * 2, 10));
    assert_eq!(tile(&imgs, 1).dimensions(), (10, 10 * 3 + 8 * 2));
    assert_eq!(tile(&[], 3).dimensions(), (0, 0));
}
