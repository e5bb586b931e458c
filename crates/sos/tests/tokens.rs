//! Object tokens of the three instructions of the paper's Table 5, with the rows of
//! `category_mapping.tsv` they need (and with the whole real file when METAEXPLORE_DATA is set).

use me_sos::{ObjectVocab, TokenOrder};

/// (raw name, mpcat40 index) rows copied from `category_mapping.tsv`, plus distractors.
const ROWS: &[(&str, u8)] = &[
    ("sink", 15),
    ("stove", 37),
    ("stand", 5),
    ("table", 5),
    ("dining table", 5),
    ("bench", 34),
    ("chair", 3),
    ("chairs", 3),
    ("pot", 39),
    ("flower", 14),
    ("book", 39),
    ("fireplace", 27),
    ("picture", 6),
    ("art", 6),
    ("wall", 1),
    ("bedside table", 13),
    ("lamp", 28),
    ("bathroom", 40),
    ("top", 40),
    ("front", 40),
    ("dish", 39),
    ("door", 4),
    ("glass door", 4),
    ("shelf", 31),
    ("void thing", 0),
];

/// mpcat40 indices by name, for readable expectations.
fn k(name: &str) -> u8 {
    match name {
        "wall" => 1,
        "chair" => 3,
        "door" => 4,
        "table" => 5,
        "picture" => 6,
        "chest_of_drawers" => 13,
        "plant" => 14,
        "sink" => 15,
        "fireplace" => 27,
        "lighting" => 28,
        "shelving" => 31,
        "seating" => 34,
        "appliances" => 37,
        "objects" => 39,
        _ => panic!("{name}"),
    }
}

fn real_rows() -> Option<Vec<(String, u8)>> {
    let dir = std::env::var_os("METAEXPLORE_DATA")?;
    let path = std::path::Path::new(&dir).join("matterport/category_mapping.tsv");
    let text = std::fs::read_to_string(path).ok()?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next()?.split('\t').collect();
    let raw = header.iter().position(|h| *h == "raw_category")?;
    let idx = header.iter().position(|h| *h == "mpcat40index")?;
    Some(
        lines
            .filter_map(|l| {
                let c: Vec<&str> = l.split('\t').collect();
                Some((c.get(raw)?.to_string(), c.get(idx)?.parse().ok()?))
            })
            .collect(),
    )
}

fn vocabs() -> Vec<ObjectVocab> {
    let mut v = vec![ObjectVocab::new(ROWS.iter().copied())];
    match real_rows() {
        Some(rows) => v.push(ObjectVocab::new(rows.iter().map(|(n, k)| (n.as_str(), *k)))),
        None => eprintln!("real category_mapping.tsv not checked: METAEXPLORE_DATA is not set"),
    }
    v
}

fn cats(vocab: &ObjectVocab, text: &str, order: TokenOrder) -> Vec<u8> {
    vocab
        .object_tokens(text, order)
        .iter()
        .map(|t| t.category)
        .collect()
}

#[test]
fn table5_r2r() {
    // Paper: [kitchen, sink, stove, stand, dish, table, chair]. Rooms have no mpcat40 class,
    // "dining table" is one phrase, "front" is a direction.
    let text = "Walk through the kitchen. Go past the sink and stove stand in front of the dining \
                table on the bench side.";
    let want: Vec<u8> = ["sink", "appliances", "table", "table", "seating"]
        .map(k)
        .to_vec();
    for v in vocabs() {
        assert_eq!(cats(&v, text, TokenOrder::Appearance), want);
    }
}

#[test]
fn table5_soon_reversed_sentences() {
    // Paper: [book, chair, pitcher, flower, table, table]: sentences in reverse order.
    let text = "This is a brand new white, rectangular wooden table, which is above a few chairs, \
                under a pot of flowers. It is in a very neat study with many books.";
    let want: Vec<u8> = ["objects", "table", "chair", "objects", "plant"]
        .map(k)
        .to_vec();
    for v in vocabs() {
        assert_eq!(cats(&v, text, TokenOrder::ReversedSentences), want);
        let fwd = cats(&v, text, TokenOrder::Appearance);
        assert_eq!(
            fwd,
            ["table", "chair", "objects", "plant", "objects"]
                .map(k)
                .to_vec()
        );
    }
}

#[test]
fn table5_reverie() {
    // Paper: [bedroom, fireplace, bed, table, stand, art]; "bedside table" is a nightstand.
    let text =
        "Go to the bedroom with the fireplace and bring me the lowest hanging small picture \
                on the right wall across from the bedside table with the lamp on it";
    let want: Vec<u8> = [
        "fireplace",
        "picture",
        "wall",
        "chest_of_drawers",
        "lighting",
    ]
    .map(k)
    .to_vec();
    for v in vocabs() {
        assert_eq!(cats(&v, text, TokenOrder::Appearance), want);
    }
}

#[test]
fn plurals_phrases_rooms_and_stop_words() {
    let v = ObjectVocab::new(ROWS.iter().copied());
    let toks = v.object_tokens(
        "Leave the bathroom through the glass doors, pass the shelves and the benches on top",
        TokenOrder::Appearance,
    );
    let got: Vec<(&str, u8)> = toks
        .iter()
        .map(|t| (t.phrase.as_str(), t.category))
        .collect();
    assert_eq!(
        got,
        vec![("glass door", 4), ("shelf", 31), ("bench", 34)],
        "bathroom is a room, doors/shelves/benches fold to singular, `top` is a direction"
    );
    assert_eq!(toks[0].word, 5, "word index of `glass`");
}

#[test]
fn no_object_words_gives_no_tokens() {
    let v = ObjectVocab::new(ROWS.iter().copied());
    assert!(v
        .object_tokens(
            "Turn left and walk forward, then stop.",
            TokenOrder::Appearance
        )
        .is_empty());
    assert!(v
        .object_tokens("", TokenOrder::ReversedSentences)
        .is_empty());
    // A void-mapped name never becomes a token.
    assert!(v
        .object_tokens("the void thing", TokenOrder::Appearance)
        .is_empty());
}

#[test]
fn rooms_read_as_their_objects_only_when_asked() {
    // mpcat40 indices of the signal objects this instruction needs; other rooms get none.
    let cat = |n: &str| match n {
        "counter" => Some(26),
        "toilet" => Some(18),
        "bed" => Some(11),
        _ => None,
    };
    let text = "Leave the bedrooms, walk through the kitchen past the sink into the bathroom.";
    for v in vocabs() {
        assert_eq!(cats(&v, text, TokenOrder::Appearance), vec![k("sink")]);
        let rooms = v.with_room_objects(cat);
        assert_eq!(
            cats(&rooms, text, TokenOrder::Appearance),
            vec![11, 26, k("sink"), 18]
        );
        // Every word is consumed but the verbs and function words.
        assert_eq!(
            rooms.unmatched_words(text),
            ["leave", "the", "walk", "through", "the", "past", "the", "into", "the"]
        );
    }
}
