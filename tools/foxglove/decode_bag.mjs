// Decode every message of an MCAP file as the Foxglove app does: @mcap/core reads the
// records (zstd chunks through @foxglove/wasm-zstd), @foxglove/rosmsg parses each
// ros2msg schema, @foxglove/rosmsg2-serialization decodes the CDR bytes.
//
//   node decode_bag.mjs FILE.mcap
//
// Prints one JSON object: per topic, its schema name, the number of messages decoded,
// the header stamps [ns] (for types with a header) and the first message decoded; and
// the errors (a schema that does not parse, a message that does not decode), each with
// its topic. Exit code 0 if every message decoded, 1 if not, 2 on bad usage.

import { readFile } from "node:fs/promises";

import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import zstd from "@foxglove/wasm-zstd";
import { McapStreamReader } from "@mcap/core";

function plain(value) {
  // JSON has no BigInt or typed arrays: numbers as text, arrays as lists.
  if (typeof value === "bigint") return value.toString();
  if (ArrayBuffer.isView(value)) return Array.from(value, plain);
  if (Array.isArray(value)) return value.map(plain);
  if (value !== null && typeof value === "object") {
    return Object.fromEntries(Object.entries(value).map(([k, v]) => [k, plain(v)]));
  }
  return value;
}

async function main() {
  if (process.argv.length !== 3) {
    console.error("usage: node decode_bag.mjs FILE.mcap");
    process.exitCode = 2;
    return;
  }
  await zstd.isLoaded;
  const reader = new McapStreamReader({
    decompressHandlers: { zstd: (data, size) => zstd.decompress(data, Number(size)) },
  });
  reader.append(await readFile(process.argv[2]));
  const schemas = new Map(); // id -> {name, reader} or {name, error}
  const channels = new Map(); // id -> {topic, schemaId}
  const topics = {};
  const errors = [];
  for (let record; (record = reader.nextRecord()); ) {
    if (record.type === "Schema") {
      if (schemas.has(record.id)) continue;
      const text = new TextDecoder().decode(record.data);
      try {
        if (record.encoding !== "ros2msg") throw new Error(`schema encoding ${record.encoding}`);
        schemas.set(record.id, { name: record.name, reader: new MessageReader(parse(text, { ros2: true })) });
      } catch (error) {
        schemas.set(record.id, { name: record.name, error: String(error.message ?? error) });
      }
    } else if (record.type === "Channel") {
      // The summary section repeats the schemas and channels: the first one counts.
      if (channels.has(record.id)) continue;
      channels.set(record.id, { topic: record.topic, schemaId: record.schemaId });
      const schema = schemas.get(record.schemaId);
      topics[record.topic] = { type: schema?.name ?? "", count: 0, stamps: [], first: null };
      if (schema?.error) errors.push({ topic: record.topic, error: `schema: ${schema.error}` });
    } else if (record.type === "Message") {
      const channel = channels.get(record.channelId);
      const schema = schemas.get(channel.schemaId);
      if (schema.error) continue;
      const entry = topics[channel.topic];
      try {
        const message = schema.reader.readMessage(record.data);
        entry.count += 1;
        const stamp = message.header?.stamp;
        if (stamp) entry.stamps.push((BigInt(stamp.sec) * 1000000000n + BigInt(stamp.nanosec)).toString());
        if (entry.first === null) entry.first = plain(message);
      } catch (error) {
        errors.push({ topic: channel.topic, error: `message ${entry.count}: ${error.message ?? error}` });
      }
    }
  }
  // exitCode, not exit(): exit() would cut a long output to a pipe short.
  process.stdout.write(JSON.stringify({ topics, errors }) + "\n");
  process.exitCode = errors.length === 0 ? 0 : 1;
}

main().catch((error) => {
  console.error(String(error.stack ?? error));
  process.exitCode = 1;
});
