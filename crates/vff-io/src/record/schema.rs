//! JSON Schema documents of the Foxglove well-known schemas a run log uses, written from
//! the schemas' documented field lists. Every nested type is inlined because Foxglove does
//! not follow `$ref`.
//!
//! The documents are built as JSON trees in `schema_doc.rs` and shipped as their compact
//! text in `schemas/`: building the trees costs about as much as a whole simulated run, so
//! a recorder must not pay it. A test checks that the texts are the trees; after changing
//! a tree, `VFF_BLESS_SCHEMAS=1 cargo test -p vff-core --features mcap schema` rewrites them.

/// The compact JSON text of the schema document of the well-known schema `name` (`null`
/// for a name this module does not know).
pub(super) fn document_text(name: &str) -> &'static str {
    match name {
        "foxglove.FrameTransform" => include_str!("schemas/foxglove.FrameTransform.json"),
        "foxglove.PoseInFrame" => include_str!("schemas/foxglove.PoseInFrame.json"),
        "foxglove.PosesInFrame" => include_str!("schemas/foxglove.PosesInFrame.json"),
        "foxglove.Grid" => include_str!("schemas/foxglove.Grid.json"),
        "foxglove.LaserScan" => include_str!("schemas/foxglove.LaserScan.json"),
        "foxglove.SceneUpdate" => include_str!("schemas/foxglove.SceneUpdate.json"),
        "foxglove.Log" => include_str!("schemas/foxglove.Log.json"),
        _ => "null",
    }
}

#[cfg(test)]
#[path = "schema_doc.rs"]
mod doc;

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::format;
    use alloc::string::ToString;

    #[test]
    fn the_shipped_schema_texts_are_the_documents() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/src/record/schemas");
        let bless = std::env::var_os("VFF_BLESS_SCHEMAS").is_some();
        for (_, name) in super::super::TOPICS {
            let text = doc::document(name).to_string();
            if bless {
                std::fs::write(format!("{dir}/{name}.json"), &text).unwrap();
            } else {
                assert_eq!(
                    document_text(name),
                    text,
                    "{name}: run with VFF_BLESS_SCHEMAS=1 to rewrite src/record/schemas"
                );
            }
        }
        assert_eq!(document_text("no.such.Schema"), "null");
    }
}
