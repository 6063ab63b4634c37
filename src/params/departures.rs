//! This tool's departures from the thesis method, each a named switch.
//!
//! Every rule that changes what the thesis's listing (with its bugs fixed)
//! would compute, and that a user may want to ablate, is one
//! [`Departure`]. All are on by default; `--thesis-method` turns all off and
//! `--without NAME` one at a time, so each can be measured alone. Fixes of
//! the listing's bugs are not departures and have no switch.
//! `docs/method.md` gives each one's problem, rule and figures.

use serde::{Serialize, Serializer};

macro_rules! departures {
    ($(
        $(#[doc = $doc:literal])+
        $variant:ident = $name:literal, numbers $numbers:literal, test $test:literal;
    )*) => {
        /// One departure from the thesis method.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Departure {
            $( $(#[doc = $doc])+ $variant, )*
        }

        impl Departure {
            pub const ALL: &'static [Departure] = &[$(Departure::$variant),*];

            /// The switch's name, as `--without` takes it.
            pub fn name(self) -> &'static str {
                match self { $(Departure::$variant => $name,)* }
            }

            /// Why it departs, in one line (the doc comment).
            pub fn reason(self) -> String {
                match self {
                    $(Departure::$variant => super::declare::help_of(&[$($doc),+]),)*
                }
            }

            /// The departure numbers of `docs/method.md` it implements.
            pub fn numbers(self) -> &'static str {
                match self { $(Departure::$variant => $numbers,)* }
            }

            /// The test that pins it.
            pub fn test(self) -> &'static str {
                match self { $(Departure::$variant => $test,)* }
            }
        }
    };
}

departures! {
    /// Fit each merged Hough line to its edge pixels (sub-degree yaw) and
    /// find its visible extent; lines without an edge run are dropped.
    RefineLines = "refine-lines", numbers "8, 14, 18", test "stages::refine::tests::fit_recovers_exact_angle_from_quantised_hough_line";
    /// Take Canny edges of the stretched grey image too: V - S misses grey
    /// structure in colour-cast water.
    GreyEdges = "grey-edges", numbers "13, 43", test "stages::edges::tests::grey_face_on_blue_water_gives_edges_on_its_outline_only";
    /// Drop edge chains too small to be structure: the rings of marine snow.
    SnowRings = "snow-rings", numbers "20", test "stages::edges::tests::rings_are_dropped_long_chains_kept";
    /// A thin ridge or groove (cable, crack) or an edge without a step
    /// between its sides cannot be the reference edge.
    Ridges = "ridges", numbers "19, 44", test "stages::profile::tests::a_thin_line_seen_from_its_flank_is_a_ridge_a_ringing_step_is_not";
    /// Long thin yellow or white blobs (beams, pipes) stay visible to the
    /// line stages; the thesis's mask erases them with the labels.
    BeamsVisible = "beams-visible", numbers "25", test "stages::interference::tests::yellow_beams_stay_visible_yellow_plates_are_masked";
    /// Video: a reference edge that jumps away from the edge tracked over
    /// the last frames gives way to a candidate that continues the track.
    TrackReference = "track-reference", numbers "24", test "temporal::tests::a_jump_away_from_the_track_takes_the_candidate_that_continues_it";
    /// Label stage: black-hat responses below --label-noise-floor are sensor
    /// noise, zeroed before the text is read.
    LabelNoiseFloor = "label-noise-floor", numbers "10", test "stages::labels::tests::plain_plate_has_no_labels";
    /// In a grainy frame the edge blur widens: grain's gradient falls with
    /// the square of the blur, a step's only with the blur.
    GrainBlur = "grain-blur", numbers "50", test "pipeline::tests::a_dim_beam_in_heavy_grain_is_the_reference";
    /// Canny's thresholds stay above the gradient of the camera's grain.
    CannyOverGrain = "canny-over-grain", numbers "40", test "stages::edges::tests::grain_makes_no_edges_where_a_step_still_makes_one";
    /// In a grainy frame the interference mask is thresholded on a median,
    /// not on the noisy hue of dark pixels.
    GrainMaskMedian = "grain-mask-median", numbers "47", test "stages::interference::tests::grain_in_dim_water_does_not_mask_the_frame";
    /// Isolated pixels and blobs smaller than a word are dropped from the
    /// interference mask before its dilation (marine snow, sensor noise).
    MaskSpeckFilter = "mask-speck-filter", numbers "9, 48", test "stages::interference::tests::snow_specks_go_text_words_stay";
    /// Black bands at the frame's sides (pillar- and letterbox) are border.
    BlackBands = "black-bands", numbers "46", test "stages::interference::tests::black_bands_are_found_and_masked_dark_water_is_not_a_band";
    /// The label stage masks a 2 px border, not the lines' 10 px: plates cut
    /// by the frame's edge keep their text.
    LabelBorder = "label-border", numbers "30", test "stages::labels::tests::dim_plate_cut_by_the_frame_beside_overlay_text_is_found";
    /// Labels are also read on V's own shadow model and on grey: the
    /// thesis's closing(grey) - V reading vanishes under a colour cast.
    CastProofInk = "cast-proof-ink", numbers "23, 37", test "stages::labels::tests::dim_green_plate_on_a_blue_surface_of_the_same_value_is_found";
    /// Ink is the Weber contrast over a floored closing, so a plate in a dim
    /// or hazy frame reads as it does in a bright one.
    WeberInk = "weber-ink", numbers "16, 45", test "stages::labels::tests::plate_in_hazy_water_is_found";
    /// The ink level rises with the frame's noise (a multiple of the
    /// contrast's 75th percentile).
    InkOverNoise = "ink-over-noise", numbers "39", test "stages::labels::tests::label_under_uneven_light_is_found";
    /// Isolated ink pixels are dropped: strokes are connected, noise specks
    /// are not.
    InkSpecks = "ink-specks", numbers "16", test "stages::labels::tests::plain_plate_has_no_labels";
    /// Text regions are where the blurred ink covers --label-density, not
    /// the thesis's histogram equalisation and Otsu.
    InkDensity = "ink-density", numbers "10, 16", test "stages::labels::tests::label_under_uneven_light_is_found";
    /// The box is the plate found around its text (with its margin; loose
    /// words absorbed), not the text blob.
    PlateBox = "plate-box", numbers "22, 30, 49", test "stages::labels::tests::turned_plates_are_level_rectangles_patches_and_posts_are_not";
    /// Plates are also found from their own outline (a bright quadrilateral
    /// against the surface, rectified and confirmed by a row of dark text):
    /// the whole plate, whatever its colour, turn or perspective.
    PlateOutline = "plate-outline", numbers "54", test "stages::labels::tests::turned_white_plate_is_boxed_edge_to_edge";
    /// Text is a row of separate letters; a dark bar or pipe is one or two
    /// long strokes.
    Letters = "letters", numbers "22", test "stages::labels::tests::turned_plates_are_level_rectangles_patches_and_posts_are_not";
    /// Text without a plate must stand well above the ink level; grain's
    /// blobs only just pass it.
    LooseTextContrast = "loose-text-contrast", numbers "41", test "stages::labels::tests::text_without_a_plate_must_stand_well_above_the_ink_level";
    /// A level line within a label plate (its text, its rim) cannot be the
    /// reference edge.
    LabelLines = "label-lines", numbers "26", test "pipeline::tests::lines_of_a_label_plate_cannot_be_the_reference";
    /// The vertical vanishing point is estimated robustly on the camera's
    /// sphere of directions and refined on every vertical edge, not as the
    /// least-squares intersection of classes 4-6.
    RobustVanishingPoint = "robust-vp", numbers "5, 31", test "stages::vanishing::tests::robust_point_ignores_lines_meeting_elsewhere";
    /// A reference line whose confidence (support along it, a steady step,
    /// few long level lines disagreeing) is below --min-confidence gives no
    /// rotation: the frame says search; on video a new reference must
    /// persist before guidance resumes.
    ReferenceConfidence = "reference-confidence", numbers "51", test "stages::confidence::tests::seabed_texture_is_not_sure_a_module_edge_is";
    /// The vertical vanishing point is found on straight segments of the
    /// grey image's gradient, fitted across each edge's profile and not
    /// hidden by the interference mask, not on the merged Hough lines.
    GradientVanishingPoint = "gradient-vp", numbers "52", test "stages::vanishing::tests::gradient_segments_fix_a_facades_vertical_to_a_tenth_of_a_degree";
    /// Steep Hough lines beyond the line cap are kept up to their own
    /// minimum: a textured surface's level lines crowded out posts and
    /// side edges.
    SteepLines = "steep-lines", numbers "53", test "stages::hough::tests::steep_lines_beyond_the_cap_are_kept_to_their_own_minimum";
}

/// The set of departures in force.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Departures {
    bits: u64,
}

impl Default for Departures {
    /// Every departure on: the tool's method.
    fn default() -> Self {
        Departures::all()
    }
}

impl Departures {
    pub fn all() -> Self {
        let mut bits = 0;
        for d in Departure::ALL {
            bits |= 1 << (*d as u64);
        }
        Departures { bits }
    }

    /// None: the thesis method (with the listing's bugs fixed).
    pub fn none() -> Self {
        Departures { bits: 0 }
    }

    pub fn on(self, d: Departure) -> bool {
        self.bits & (1 << (d as u64)) != 0
    }

    pub fn without(mut self, d: Departure) -> Self {
        self.bits &= !(1 << (d as u64));
        self
    }

    /// True when no departure is on.
    pub fn is_thesis(self) -> bool {
        self.bits == 0
    }

    pub fn by_name(name: &str) -> Option<Departure> {
        Departure::ALL.iter().copied().find(|d| d.name() == name)
    }

    /// The names of the departures turned off, in declaration order.
    pub fn off(self) -> Vec<&'static str> {
        Departure::ALL
            .iter()
            .filter(|d| !self.on(**d))
            .map(|d| d.name())
            .collect()
    }
}

/// Serialised as the names turned off (`[]` for the tool's method), so a
/// summary says what was ablated.
impl Serialize for Departures {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.off().serialize(s)
    }
}

/// The departures as plain text (the `departures` subcommand).
pub fn plain_list() -> String {
    let mut out = String::new();
    for d in Departure::ALL {
        out.push_str(&format!(
            "{:<20} (departures {}) {}\n{:<20} pinned by {}\n",
            d.name(),
            d.numbers(),
            d.reason(),
            "",
            d.test()
        ));
    }
    out
}

/// The departures as a Markdown table (`departures --markdown`).
pub fn markdown_table() -> String {
    let mut out = String::from("| switch | departures | why | pinned by |\n|---|---|---|---|\n");
    for d in Departure::ALL {
        out.push_str(&format!(
            "| `{}` | {} | {} | `{}` |\n",
            d.name(),
            d.numbers(),
            d.reason(),
            d.test()
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_found() {
        for d in Departure::ALL {
            assert_eq!(Departures::by_name(d.name()), Some(*d));
            assert!(!d.reason().is_empty());
        }
        let mut names: Vec<_> = Departure::ALL.iter().map(|d| d.name()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), Departure::ALL.len());
        assert!(Departure::ALL.len() < 64);
    }

    /// The test named for each departure exists where its path says.
    #[test]
    fn each_pinning_test_exists() {
        for d in Departure::ALL {
            let path: Vec<&str> = d.test().split("::").collect();
            let (name, module) = path.split_last().unwrap();
            assert_eq!(module.last(), Some(&"tests"), "{}", d.test());
            let file = format!(
                "{}/src/{}.rs",
                env!("CARGO_MANIFEST_DIR"),
                module[..module.len() - 1].join("/")
            );
            let source = std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("{file}: {e}"));
            assert!(
                source.contains(&format!("fn {name}()")),
                "{}: no test {name} in {file}",
                d.name()
            );
        }
    }

    #[test]
    fn all_none_and_without() {
        let all = Departures::all();
        assert!(Departure::ALL.iter().all(|d| all.on(*d)));
        assert!(Departures::none().is_thesis());
        let one = all.without(Departure::Ridges);
        assert!(!one.on(Departure::Ridges) && one.on(Departure::RefineLines));
        assert_eq!(one.off(), vec!["ridges"]);
        assert_eq!(serde_json::to_string(&all).unwrap(), "[]");
    }
}
