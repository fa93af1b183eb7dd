//! `symbench figures --out DIR`: every figure is written as SVG and PNG, non-empty; each PNG
//! carries the PNG signature and decodes to the figure's size; each SVG parses as XML with an
//! `<svg>` root of that size and the figure's title in its text, and no raw TeX in any text; the
//! JSON lists exactly the files written, in figure-number order, with their sizes; nothing temporary is left behind. An `--out` that cannot be a
//! folder is an error (exit 2) that names it.

mod common;

use std::io::Cursor;
use std::path::Path;

use common::*;

/// Every figure in figure-number order: file stem, pixel size, and a phrase of its title.
const FIGURES: [(&str, u32, u32, &str); 6] = [
    ("fig2-model", 1100, 1180, "Fig. 2"),
    ("fig3-4-trajectory-input", 1600, 1440, "Figs. 3–4"),
    ("fig5-zoom-model", 1600, 880, "Fig. 5"),
    ("fig6-7-zoom-trajectory-input", 1700, 880, "Figs. 6–7"),
    ("fig8-zoom-history", 1700, 930, "Fig. 8"),
    ("comparison-quantizers", 1700, 900, "per quantizer"),
];

const PNG_SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";

fn check_png(path: &Path, width: u32, height: u32) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(bytes.starts_with(PNG_SIGNATURE), "{} lacks the PNG signature", path.display());
    let mut reader = png::Decoder::new(Cursor::new(&bytes[..])).read_info().expect("the PNG header decodes");
    let mut pixels = vec![0; reader.output_buffer_size().expect("a buffer size")];
    let frame = reader.next_frame(&mut pixels).expect("the PNG's pixels decode");
    assert_eq!((frame.width, frame.height), (width, height), "{}", path.display());
    // Not a blank image: the white background and at least some ink.
    assert!(pixels.iter().any(|p| *p < 128), "{} has no dark pixel", path.display());
}

fn check_svg(path: &Path, width: u32, height: u32, title: &str) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let doc =
        roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{} is not XML: {e}", path.display()));
    let svg = doc.root_element();
    assert_eq!(svg.tag_name().name(), "svg");
    assert_eq!(svg.attribute("width"), Some(width.to_string().as_str()));
    assert_eq!(svg.attribute("height"), Some(height.to_string().as_str()));
    let texts: Vec<&str> =
        doc.descendants().filter(|n| n.has_tag_name("text")).filter_map(|n| n.text()).collect();
    assert!(texts.iter().any(|t| t.contains(title)), "{}: no text contains {title:?}", path.display());
    // Raw TeX (T_{0.2,0.2}) would be printed as it is typed.
    for t in &texts {
        assert!(!t.contains("_{") && !t.contains('\\'), "{}: raw TeX in {t:?}", path.display());
    }
    assert!(
        texts.iter().any(|t| t.contains("x1 (rad)") || t.contains("t (s)")),
        "{}: axes unlabelled",
        path.display()
    );
}

#[test]
fn figures_writes_every_figure_as_svg_and_png() {
    let out = temp_dir("figures").join("made/by/figures");
    let output = symbench(&["figures", "--out", arg(&out), "--json"]);
    assert_eq!(output.status.code(), Some(0), "{}", String::from_utf8_lossy(&output.stderr));
    let report = json_of(&output);
    let files = report["files"].as_array().expect("a files array");
    assert_eq!(files.len(), 2 * FIGURES.len());
    for (stem, width, height, title) in FIGURES {
        check_png(&out.join(format!("{stem}.png")), width, height);
        check_svg(&out.join(format!("{stem}.svg")), width, height, title);
    }
    let mut listed = Vec::new();
    for f in files {
        let path = Path::new(f["path"].as_str().expect("a path"));
        let size = std::fs::metadata(path).expect("a listed file exists").len();
        assert!(size > 0);
        assert_eq!(f["bytes"].as_u64(), Some(size), "{}", path.display());
        listed.push(path.file_name().expect("a file name").to_string_lossy().into_owned());
    }
    let mut on_disk: Vec<String> = std::fs::read_dir(&out)
        .expect("the folder")
        .map(|e| e.expect("an entry").file_name().to_string_lossy().into_owned())
        .collect();
    on_disk.sort();
    let stems: Vec<String> =
        listed.iter().map(|f| f.rsplit_once('.').map_or(f.clone(), |(s, _)| s.into())).collect();
    let in_order: Vec<String> = FIGURES.iter().flat_map(|f| [f.0.to_string(), f.0.to_string()]).collect();
    assert_eq!(stems, in_order, "listed in figure-number order");
    listed.sort();
    assert_eq!(listed, on_disk, "exactly the listed files, no temporary ones");
    assert_eq!(report["total_bytes"].as_u64(), Some(files.iter().filter_map(|f| f["bytes"].as_u64()).sum()));
}

#[test]
fn an_out_that_cannot_be_a_folder_is_an_error_naming_it() {
    let dir = temp_dir("figures-bad");
    let file = dir.join("a-file");
    std::fs::write(&file, "not a folder").expect("write");
    for out in [file.clone(), file.join("figures")] {
        let output = symbench(&["figures", "--out", arg(&out)]);
        assert_eq!(output.status.code(), Some(2));
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(stderr.contains(arg(&out)) && stderr.contains("cannot write into this folder"), "{stderr}");
        assert!(output.stdout.is_empty());
    }
    assert_eq!(std::fs::read_dir(&dir).expect("dir").count(), 1, "nothing written beside the file");
}
