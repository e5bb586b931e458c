//! What the synthetic houses are furnished with: room types and the objects each holds, with
//! raw names (as Matterport annotators write them) mapped to mpcat40 categories.

/// Where an object stands in its room.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Place {
    /// Against a wall, its depth facing the room.
    Wall,
    /// Free-standing near the middle.
    Middle,
    /// Hung on a wall (its bottom above the floor).
    High,
}

/// An object kind: raw name, mpcat40 index, size `[width, depth, height]` in metres.
#[derive(Debug, Clone, Copy)]
pub struct Kind {
    pub name: &'static str,
    pub category: u8,
    pub size: [f64; 3],
    pub place: Place,
}

const fn k(name: &'static str, category: u8, size: [f64; 3], place: Place) -> Kind {
    Kind {
        name,
        category,
        size,
        place,
    }
}

use Place::{High, Middle, Wall};

/// A room type with its furniture: (kind, how many at most); the first kind always appears.
pub struct RoomType {
    pub name: &'static str,
    pub furniture: &'static [(Kind, usize)],
}

pub const ROOMS: &[RoomType] = &[
    RoomType {
        name: "living room",
        furniture: &[
            (k("sofa", 10, [2.2, 0.9, 0.9], Wall), 1),
            (k("coffee#table", 5, [1.1, 0.6, 0.45], Middle), 1),
            (k("tv", 22, [1.2, 0.15, 0.7], High), 1),
            (k("cushion", 8, [0.45, 0.45, 0.45], Middle), 2),
            (k("fireplace", 27, [1.5, 0.5, 1.1], Wall), 1),
            (k("plant", 14, [0.5, 0.5, 1.2], Wall), 1),
        ],
    },
    RoomType {
        name: "kitchen",
        furniture: &[
            (k("refrigerator", 37, [0.9, 0.75, 1.8], Wall), 1),
            (k("kitchen#counter", 26, [2.4, 0.65, 0.95], Wall), 1),
            (k("sink", 15, [0.8, 0.55, 0.3], Wall), 1),
            (k("kitchen#cabinet", 7, [1.6, 0.4, 0.8], High), 1),
            (k("stool", 19, [0.4, 0.4, 0.7], Middle), 2),
            (k("oven", 37, [0.75, 0.65, 0.9], Wall), 1),
        ],
    },
    RoomType {
        name: "bedroom",
        furniture: &[
            (k("bed", 11, [1.7, 2.1, 0.6], Wall), 1),
            (k("dresser", 13, [1.3, 0.5, 0.9], Wall), 1),
            (k("lamp", 28, [0.35, 0.35, 0.6], Wall), 1),
            (k("curtain", 12, [1.6, 0.15, 2.2], Wall), 1),
            (k("mirror", 21, [0.7, 0.05, 1.0], High), 1),
            (k("clothes", 38, [0.8, 0.4, 0.8], Wall), 1),
        ],
    },
    RoomType {
        name: "bathroom",
        furniture: &[
            (k("toilet", 18, [0.45, 0.7, 0.8], Wall), 1),
            (k("bathtub", 25, [1.7, 0.8, 0.6], Wall), 1),
            (k("bathroom#sink", 15, [0.7, 0.5, 0.9], Wall), 1),
            (k("towel", 20, [0.5, 0.1, 0.8], High), 1),
            (k("shower", 23, [0.9, 0.9, 2.1], Wall), 1),
            (k("mirror", 21, [0.8, 0.05, 0.9], High), 1),
        ],
    },
    RoomType {
        name: "dining room",
        furniture: &[
            (k("dining#table", 5, [1.8, 1.0, 0.75], Middle), 1),
            (k("chair", 3, [0.5, 0.5, 0.95], Middle), 4),
            (k("chandelier", 28, [0.8, 0.8, 0.5], High), 1),
            (k("picture", 6, [0.9, 0.05, 0.7], High), 1),
            (k("cabinet", 7, [1.2, 0.45, 1.0], Wall), 1),
        ],
    },
    RoomType {
        name: "office",
        furniture: &[
            (k("desk", 5, [1.4, 0.7, 0.75], Wall), 1),
            (k("office#chair", 3, [0.6, 0.6, 1.0], Middle), 1),
            (k("bookshelf", 31, [1.0, 0.35, 1.9], Wall), 1),
            (k("computer#monitor", 22, [0.6, 0.2, 0.45], Wall), 1),
            (k("whiteboard", 35, [1.5, 0.05, 1.0], High), 1),
        ],
    },
    RoomType {
        name: "hallway",
        furniture: &[
            (k("picture", 6, [0.8, 0.05, 0.6], High), 2),
            (k("plant", 14, [0.5, 0.5, 1.1], Wall), 1),
            (k("bench", 34, [1.2, 0.4, 0.5], Wall), 1),
            (k("railing", 30, [2.0, 0.1, 1.0], Wall), 1),
        ],
    },
    RoomType {
        name: "laundry room",
        furniture: &[
            (k("washing#machine", 37, [0.6, 0.6, 0.85], Wall), 1),
            (k("shelf", 31, [1.0, 0.35, 1.6], Wall), 1),
            (k("towel", 20, [0.5, 0.1, 0.8], High), 1),
            (k("clothes", 38, [0.7, 0.5, 0.6], Middle), 1),
        ],
    },
];

/// Every (raw name, mpcat40 index) pair the synthetic world uses, for its
/// `category_mapping.tsv`. Door and window are added for doorways and outer walls.
pub fn raw_names() -> Vec<(&'static str, u8)> {
    let mut v: Vec<(&str, u8)> = ROOMS
        .iter()
        .flat_map(|r| r.furniture.iter().map(|(k, _)| (k.name, k.category)))
        .chain([("door", 4), ("window", 9)])
        .collect();
    v.sort();
    v.dedup();
    v
}

pub const DOOR: Kind = k("door", 4, [0.9, 0.1, 2.05], Wall);
pub const WINDOW: Kind = k("window", 9, [1.2, 0.1, 1.2], High);

/// The word an instruction uses for a raw name (`coffee#table` -> `coffee table`).
pub fn spoken(name: &str) -> String {
    match name {
        "tv" => "tv".into(),
        other => other.replace('#', " "),
    }
}
