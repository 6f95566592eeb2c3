//! A picture of a map as SVG text: roadmap, landmarks coloured by LEPD group, optional start,
//! goal, planned path, sensor range circles and a legend of the groups.
//!
//! Drawn with plotters' SVG backend like the analysis figures. The output depends only on the
//! inputs, so pictures are reproducible. World frame: x right, y up (the SVG y axis is
//! flipped); equal scale on both axes.

use nalgebra::Point2;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::{GroupKind, Map};

/// Colours for groups, cycled; always-present landmarks are drawn black.
const PALETTE: [RGBColor; 8] = [
    RGBColor(0xd6, 0x27, 0x28),
    RGBColor(0x1f, 0x77, 0xb4),
    RGBColor(0x2c, 0xa0, 0x2c),
    RGBColor(0x94, 0x67, 0xbd),
    RGBColor(0xff, 0x7f, 0x0e),
    RGBColor(0x17, 0xbe, 0xcf),
    RGBColor(0xe3, 0x77, 0xc2),
    RGBColor(0x8c, 0x56, 0x4b),
];

/// Width of the drawing area, pixels (height follows the map's aspect ratio).
const WIDTH_PX: f64 = 800.0;

/// What to draw on top of the map.
#[derive(Debug, Clone, Default)]
pub struct Overlay {
    /// Title line at the top.
    pub title: String,
    /// Start position, world frame, metres.
    pub start: Option<Point2<f64>>,
    /// Goal position, world frame, metres.
    pub goal: Option<Point2<f64>>,
    /// The planned path as world points (start, roadmap nodes, goal), metres.
    pub path: Vec<Point2<f64>>,
    /// If given, a dashed circle of this radius (metres) around every landmark.
    pub sensor_range_m: Option<f64>,
}

/// Renders `map` with `overlay` as a standalone SVG document, drawn with plotters' SVG
/// backend (text in the embedded DejaVu Sans registered by
/// [`crate::fonts::register_plot_font`]). A drawing failure (none is expected for an
/// in-memory SVG) is logged and leaves the picture incomplete.
pub fn render(map: &Map, overlay: &Overlay) -> String {
    crate::fonts::register_plot_font();
    let layout = Layout::of(map, overlay);
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (layout.width_px, layout.height_px))
            .into_drawing_area();
        if let Err(e) = draw(&root, &layout, map, overlay) {
            tracing::error!("map picture {:?}: {e}", overlay.title);
        }
    }
    out
}

/// Where things go: the world window (metres, padded around everything drawn), its pixel
/// rectangle (equal scale on both axes), and the whole picture's size.
struct Layout {
    x_m: std::ops::Range<f64>,
    y_m: std::ops::Range<f64>,
    /// Pixels per metre.
    scale: f64,
    /// Pixel height of the map window.
    map_px: i32,
    width_px: u32,
    height_px: u32,
}

/// Blank border around the map window, pixels (the title sits in the top one).
const MARGIN_PX: i32 = 40;
/// Height of one legend line, pixels.
const LEGEND_LINE_PX: i32 = 20;

impl Layout {
    fn of(map: &Map, overlay: &Overlay) -> Self {
        let mut pts: Vec<Point2<f64>> = map.roadmap().nodes().to_vec();
        pts.extend(map.landmark_positions().iter().copied());
        pts.extend(overlay.start);
        pts.extend(overlay.goal);
        pts.extend(overlay.path.iter().copied());
        let (mut min_x, mut max_x, mut min_y, mut max_y) = (0.0f64, 1.0f64, 0.0f64, 1.0f64);
        let finite: Vec<&Point2<f64>> = pts
            .iter()
            .filter(|p| p.x.is_finite() && p.y.is_finite())
            .collect();
        if let Some(first) = finite.first() {
            (min_x, max_x, min_y, max_y) = (first.x, first.x, first.y, first.y);
            for p in &finite {
                min_x = min_x.min(p.x);
                max_x = max_x.max(p.x);
                min_y = min_y.min(p.y);
                max_y = max_y.max(p.y);
            }
        }
        let pad = overlay
            .sensor_range_m
            .filter(|r| r.is_finite())
            .unwrap_or(0.0)
            .max(0.05 * (max_x - min_x).max(max_y - min_y));
        let pad = if pad > 0.0 { pad } else { 1.0 };
        let (min_x, max_x, min_y, max_y) = (min_x - pad, max_x + pad, min_y - pad, max_y + pad);
        let scale = WIDTH_PX / (max_x - min_x);
        // Bounded so a degenerate (very tall, thin) map cannot ask for a huge picture.
        let map_px = ((max_y - min_y) * scale).round().clamp(1.0, 20_000.0) as i32;
        let legend_px = LEGEND_LINE_PX * (map.groups().len() as i32 + 2);
        Self {
            x_m: min_x..max_x,
            y_m: min_y..max_y,
            scale,
            map_px,
            width_px: (WIDTH_PX as i32 + 2 * MARGIN_PX) as u32,
            height_px: (map_px + 2 * MARGIN_PX + legend_px) as u32,
        }
    }
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    layout: &Layout,
    map: &Map,
    overlay: &Overlay,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    root.draw(&Text::new(
        overlay.title.as_str(),
        (MARGIN_PX, 12),
        ("sans-serif", 20).into_font().color(&BLACK),
    ))?;
    // World frame x right, y up: the y range maps bottom-up onto the pixel rows.
    let world = root
        .clone()
        .apply_coord_spec(Cartesian2d::<RangedCoordf64, RangedCoordf64>::new(
            layout.x_m.clone(),
            layout.y_m.clone(),
            (
                MARGIN_PX..MARGIN_PX + WIDTH_PX as i32,
                // Plotters maps a range's start to the pixel range's start: bottom row first.
                MARGIN_PX + layout.map_px..MARGIN_PX,
            ),
        ));
    let at = |p: &Point2<f64>| (p.x, p.y);
    let small = ("sans-serif", 12).into_font();
    let label = ("sans-serif", 15).into_font();
    // Sensor range circles (under everything else).
    if let Some(r) = overlay.sensor_range_m.filter(|r| r.is_finite() && *r > 0.0) {
        let r_px = (r * layout.scale).round().clamp(1.0, 1e6) as i32;
        for (i, p) in map.landmark_positions().iter().enumerate() {
            world.draw(&Circle::new(
                at(p),
                r_px,
                colour_of(map, i).mix(0.35).stroke_width(1),
            ))?;
        }
    }
    // Roadmap edges and nodes (numbered when there are few).
    let nodes = map.roadmap().nodes();
    for (a, b) in map.roadmap().edges() {
        if let (Some(pa), Some(pb)) = (nodes.get(a), nodes.get(b)) {
            world.draw(&PathElement::new(
                vec![at(pa), at(pb)],
                EDGE.stroke_width(1),
            ))?;
        }
    }
    let label_nodes = nodes.len() <= 60;
    for (i, p) in nodes.iter().enumerate() {
        world.draw(&(EmptyElement::at(at(p)) + Circle::new((0, 0), 4, NODE.filled())))?;
        if label_nodes {
            world.draw(
                &(EmptyElement::at(at(p))
                    + Text::new(i.to_string(), (5, -15), small.color(&NODE_LABEL))),
            )?;
        }
    }
    // The path.
    if overlay.path.len() >= 2 {
        world.draw(&PathElement::new(
            overlay.path.iter().map(at).collect::<Vec<_>>(),
            PATH.mix(0.8).stroke_width(3),
        ))?;
    }
    // Landmarks: 8 px squares coloured by group, labelled with their tag id.
    let label_landmarks = map.landmarks().len() <= 40;
    for (i, l) in map.landmarks().iter().enumerate() {
        let c = colour_of(map, i);
        world.draw(
            &(EmptyElement::at(at(&l.position)) + Rectangle::new([(-4, -4), (4, 4)], c.filled())),
        )?;
        if label_landmarks {
            world.draw(
                &(EmptyElement::at(at(&l.position))
                    + Text::new(l.id.to_string(), (6, 2), label.color(&c))),
            )?;
        }
    }
    for (p, c, name) in [
        (overlay.start, START, "start"),
        (overlay.goal, GOAL, "goal"),
    ] {
        if let Some(p) = p {
            world.draw(
                &(EmptyElement::at(at(&p))
                    + Circle::new((0, 0), 7, c.filled())
                    + Text::new(name, (9, -6), label.color(&c))),
            )?;
        }
    }
    // Legend, under the map.
    let mut y = MARGIN_PX + layout.map_px + MARGIN_PX + 4;
    let entry = |colour: RGBColor, text: String, y: i32| {
        root.draw(&Rectangle::new(
            [(MARGIN_PX, y), (MARGIN_PX + 10, y + 10)],
            colour.filled(),
        ))?;
        root.draw(&Text::new(text, (MARGIN_PX + 16, y), label.color(&BLACK)))
    };
    entry(BLACK, "always present".to_string(), y)?;
    for (gi, g) in map.groups().iter().enumerate() {
        y += LEGEND_LINE_PX;
        let params = match &g.kind {
            GroupKind::Independent { p_present } => {
                let first = p_present.first().copied().unwrap_or(0.0);
                if p_present.iter().all(|&p| p == first) {
                    format!("p_present = {first}")
                } else {
                    "p_present per landmark".to_string()
                }
            }
            GroupKind::Latent {
                p_no_landmarks,
                p_present_given_any,
            } => format!(
                "p_no_landmarks = {p_no_landmarks}, p_present_given_any = {p_present_given_any}"
            ),
            GroupKind::Mutex => "exactly one present".to_string(),
            GroupKind::Table { rows } => format!("{} rows", rows.len()),
        };
        entry(
            group_colour(gi),
            format!(
                "group {gi}: {} ({} landmarks), {params}",
                g.kind.name(),
                g.members.len()
            ),
            y,
        )?;
    }
    root.present()
}

const EDGE: RGBColor = RGBColor(0xbb, 0xbb, 0xbb);
const NODE: RGBColor = RGBColor(0x77, 0x77, 0x77);
const NODE_LABEL: RGBColor = RGBColor(0x55, 0x55, 0x55);
const PATH: RGBColor = RGBColor(0x00, 0x50, 0xff);
const START: RGBColor = RGBColor(0x00, 0xa0, 0x00);
const GOAL: RGBColor = RGBColor(0xe0, 0x00, 0x00);

fn group_colour(group: usize) -> RGBColor {
    PALETTE.get(group % PALETTE.len()).copied().unwrap_or(BLACK)
}

fn colour_of(map: &Map, index: usize) -> RGBColor {
    map.group_of(index).map_or(BLACK, group_colour)
}
