//! Pictures of hands: each hand drawn from the palm and from the thumb side, coloured
//! by contact zone, in a grid (one column a hand). The views are in MANO's template
//! frame (fingers toward -x, palm facing -y), so a hand with zero global orientation
//! stands fingers up.

use harness::hand::skinned::NO_ZONE;
use harness::hand::HandMesh;
use image::RgbImage;

use crate::raster::{render, tile, Colour, Shape, View};

/// Skin, and one colour per contact zone (palm, index, middle, ring, pinky, thumb).
pub const SKIN: [u8; 3] = [226, 190, 160];
pub const ZONE_COLOURS: [[u8; 3]; 6] = [
    [214, 69, 65],
    [66, 133, 244],
    [15, 157, 88],
    [244, 180, 0],
    [171, 71, 188],
    [0, 172, 193],
];

/// The palm view and the thumb-side view.
pub const VIEWS: [View; 2] = [
    View {
        forward: [0.0, 1.0, 0.0],
        up: [-1.0, 0.0, 0.0],
    },
    View {
        forward: [0.0, 0.0, -1.0],
        up: [-1.0, 0.0, 0.0],
    },
];

/// Each vertex's colour: its zone's, or skin (also for hands without zones).
pub fn zone_colours(hand: &HandMesh) -> Vec<[u8; 3]> {
    match &hand.contact_zones {
        Some(zones) => zones
            .iter()
            .map(|&z| match z {
                NO_ZONE => SKIN,
                z => ZONE_COLOURS.get(z as usize).copied().unwrap_or(SKIN),
            })
            .collect(),
        None => vec![SKIN; hand.vertices.len()],
    }
}

/// The hands side by side, the palm views above the thumb-side views; each picture
/// `size` pixels square.
pub fn hand_sheet(hands: &[HandMesh], size: u32) -> RgbImage {
    let colours: Vec<Vec<[u8; 3]>> = hands.iter().map(zone_colours).collect();
    let images: Vec<RgbImage> = VIEWS
        .iter()
        .flat_map(|view| {
            hands.iter().zip(&colours).map(move |(hand, colours)| {
                let shape = Shape {
                    vertices: &hand.vertices,
                    faces: &hand.closed_faces,
                    colour: Colour::PerVertex(colours),
                };
                render(&[shape], *view, size, size)
            })
        })
        .collect();
    tile(&images, hands.len().max(1))
}
