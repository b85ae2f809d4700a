// Decodes every message of rosbag2 MCAP files with Foxglove's own libraries (@mcap/core,
// @foxglove/rosmsg, @foxglove/rosmsg2-serialization), the way the Foxglove app reads a bag, and
// prints one JSON summary per file: per topic its schema, message count, decode failures,
// channel metadata (offered QoS); the child frames /tf and /tf_static name; the length of
// /robot_description; non-finite numbers found in the reachable_space messages.
//
//   node tools/foxglove_decode/decode_mcap.mjs BAG/x.mcap [...]   (npm ci in that folder first)
import { readFileSync } from "node:fs";
import { McapStreamReader } from "@mcap/core";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import { decompress } from "fzstd";

function nonFinite(value) {
  if (typeof value === "number") return Number.isFinite(value) ? 0 : 1;
  if (value instanceof Float64Array || value instanceof Float32Array) {
    return value.reduce((n, v) => n + (Number.isFinite(v) ? 0 : 1), 0);
  }
  if (Array.isArray(value)) return value.reduce((n, v) => n + nonFinite(v), 0);
  if (value !== null && typeof value === "object") {
    return Object.values(value).reduce((n, v) => n + nonFinite(v), 0);
  }
  return 0;
}

function summarize(path) {
  const reader = new McapStreamReader({
    decompressHandlers: { zstd: (buffer, size) => decompress(buffer, new Uint8Array(Number(size))) },
  });
  reader.append(readFileSync(path));
  const schemas = new Map();
  const channels = new Map();
  const topics = {};
  const tfChildren = { "/tf": new Set(), "/tf_static": new Set() };
  let robotDescription = 0;
  let urdfLinks = [];
  let record;
  while ((record = reader.nextRecord()) !== undefined) {
    if (record.type === "Schema" && !schemas.has(record.id)) {
      schemas.set(record.id, record);
    } else if (record.type === "Channel" && !channels.has(record.id)) {  // summary repeats it
      const schema = schemas.get(record.schemaId);
      const text = new TextDecoder().decode(schema.data);
      channels.set(record.id, {
        topic: record.topic,
        reader: new MessageReader(parse(text, { ros2: true })),
      });
      topics[record.topic] = {
        schema: schema.name, encoding: schema.encoding, messageEncoding: record.messageEncoding,
        metadata: Object.fromEntries(record.metadata), count: 0, failed: 0, nonFinite: 0,
      };
    } else if (record.type === "Message") {
      const channel = channels.get(record.channelId);
      const entry = topics[channel.topic];
      let msg;
      try {
        msg = channel.reader.readMessage(record.data);
      } catch (error) {
        entry.failed += 1;
        entry.error = String(error);
        continue;
      }
      entry.count += 1;
      if (channel.topic.includes("reachable_space")) entry.nonFinite += nonFinite(msg);
      if (channel.topic in tfChildren) {
        for (const t of msg.transforms) tfChildren[channel.topic].add(t.child_frame_id);
      }
      if (channel.topic === "/robot_description") {
        robotDescription = msg.data.length;
        urdfLinks = [...msg.data.matchAll(/<link\s+name="([^"]+)"/g)].map((m) => m[1]);
      }
    }
  }
  return {
    path, topics, robotDescription, urdfLinks,
    tf: [...tfChildren["/tf"]].sort(), tfStatic: [...tfChildren["/tf_static"]].sort(),
  };
}

const files = process.argv.slice(2);
if (files.length === 0) {
  console.error("usage: node decode_mcap.mjs FILE.mcap [...]");
  process.exit(2);
}
console.log(JSON.stringify(files.map(summarize)));
