//! The few writing helpers the ESI needs on top of quick-xml's writer: a text element, a hex
//! number as ETG.2000 spells it (`#x1A00`).

use std::io;

use quick_xml::Writer;
use quick_xml::events::BytesText;

/// The writer the ESI is built with: an in-memory buffer, two-space indentation.
pub(super) type Xml = Writer<Vec<u8>>;

/// `<name>value</name>`.
pub(super) fn text(w: &mut Xml, name: &str, value: &str) -> io::Result<()> {
    w.create_element(name)
        .write_text_content(BytesText::new(value))?;
    Ok(())
}

/// ETG.2000's hex notation with `digits` digits: `#x` then upper-case hex.
pub(super) fn hex(value: u32, digits: usize) -> String {
    format!("#x{value:0digits$X}")
}
