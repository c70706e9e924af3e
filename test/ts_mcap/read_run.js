#!/usr/bin/env node
// Read a shimmy_ros run file with Foxglove's TypeScript MCAP libraries and print a JSON summary.
//
// The file is opened with @mcap/core's indexed reader (the one Foxglove uses for local files:
// it needs the summary, the chunk indexes and the footer), zstd chunks are inflated by
// @foxglove/wasm-zstd, every channel's ros2msg schema is parsed by @foxglove/rosmsg and every
// message is decoded from CDR by @foxglove/rosmsg2-serialization.
//
// Usage: node read_run.js RUN.mcap [--samples N]
// Prints to stdout: {"profile", "library", "statistics", "metadata", "topics": {topic: {...}}};
// per topic the schema name and encoding, the message encoding, the message count, the first
// and last log times (nanoseconds, as decimal strings), the messages that decoded, those that
// left trailing bytes; for /tf the transforms of the first N messages and of the last one,
// for /tf_static all of them, for /gear_states the names and the positions of every message.
// A file that cannot be read: one line "read_run: FILE: reason" on stderr, exit 2.
'use strict';

const fs = require('node:fs/promises');
const { McapIndexedReader } = require('@mcap/core');
const { FileHandleReadable } = require('@mcap/nodejs');
const { parse } = require('@foxglove/rosmsg');
const { MessageReader } = require('@foxglove/rosmsg2-serialization');
const zstd = require('@foxglove/wasm-zstd');

function usage(message) {
  process.stderr.write(`read_run: ${message}\nusage: node read_run.js RUN.mcap [--samples N]\n`);
  process.exit(2);
}

function parseArgs(argv) {
  const args = { file: undefined, samples: 5 };
  for (let i = 0; i < argv.length; i++) {
    if (argv[i] === '--samples') {
      const n = Number(argv[++i]);
      if (!Number.isInteger(n) || n < 0) {
        usage(`--samples = ${argv[i]} is not a count`);
      }
      args.samples = n;
    } else if (args.file === undefined) {
      args.file = argv[i];
    } else {
      usage(`unexpected argument ${argv[i]}`);
    }
  }
  if (args.file === undefined) {
    usage('no run file given');
  }
  return args;
}

function stamp(header) {
  return (BigInt(header.stamp.sec) * 1000000000n + BigInt(header.stamp.nanosec)).toString();
}

function transforms(message) {
  return message.transforms.map((t) => ({
    stamp: stamp(t.header),
    frame_id: t.header.frame_id,
    child_frame_id: t.child_frame_id,
    translation: [t.transform.translation.x, t.transform.translation.y,
      t.transform.translation.z],
    rotation: [t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
      t.transform.rotation.w],
  }));
}

async function summarise(reader, samples) {
  const readers = new Map();
  const topics = {};
  for (const [id, channel] of reader.channelsById) {
    const schema = reader.schemasById.get(channel.schemaId);
    if (schema === undefined) {
      throw new Error(`channel ${channel.topic} names schema ${channel.schemaId}, not in the file`);
    }
    if (schema.encoding !== 'ros2msg' || channel.messageEncoding !== 'cdr') {
      throw new Error(`channel ${channel.topic}: ${schema.encoding}/${channel.messageEncoding},` +
        ' not ros2msg/cdr');
    }
    const definitions = parse(new TextDecoder().decode(schema.data), { ros2: true });
    readers.set(id, new MessageReader(definitions));
    topics[channel.topic] = {
      channel_id: id, schema: schema.name, schema_encoding: schema.encoding,
      message_encoding: channel.messageEncoding, count: 0, decoded: 0, trailing_bytes: 0,
      first_log_time: null, last_log_time: null, log_times_ordered: true,
    };
  }
  const lastTf = {};
  for await (const record of reader.readMessages({ validateCrcs: true })) {
    const channel = reader.channelsById.get(record.channelId);
    const entry = topics[channel.topic];
    const value = readers.get(record.channelId).readMessage(record.data);
    entry.count += 1;
    entry.decoded += 1;
    if (readers.get(record.channelId).lastReadHadTrailingBytes()) {
      entry.trailing_bytes += 1;
    }
    const logTime = record.logTime.toString();
    if (entry.first_log_time === null) {
      entry.first_log_time = logTime;
    } else if (record.logTime < BigInt(entry.last_log_time)) {
      entry.log_times_ordered = false;
    }
    entry.last_log_time = logTime;
    if (channel.topic === '/tf') {
      const item = { log_time: logTime, transforms: transforms(value) };
      entry.samples = entry.samples || [];
      if (entry.samples.length < samples) {
        entry.samples.push(item);
      }
      lastTf.item = item;
    } else if (channel.topic === '/tf_static') {
      entry.samples = entry.samples || [];
      entry.samples.push({ log_time: logTime, transforms: transforms(value) });
    } else if (channel.topic === '/gear_states') {
      entry.names = value.name;
      entry.log_times = entry.log_times || [];
      entry.positions = entry.positions || [];
      entry.log_times.push(logTime);
      entry.positions.push(Array.from(value.position));
    } else if (channel.topic === '/robot_description') {
      entry.data_length = value.data.length;
      entry.robot_name = (/<robot name="([^"]*)"/.exec(value.data) || [null, null])[1];
    }
  }
  if (lastTf.item !== undefined) {
    topics['/tf'].last = lastTf.item;
  }
  const stats = reader.statistics;
  const metadata = [];
  for await (const record of reader.readMetadata()) {
    metadata.push(record.name);
  }
  return {
    profile: reader.header.profile,
    library: reader.header.library,
    statistics: stats === undefined ? null : {
      message_count: stats.messageCount.toString(),
      channel_count: stats.channelCount,
      schema_count: stats.schemaCount,
      chunk_count: stats.chunkCount,
      message_start_time: stats.messageStartTime.toString(),
      message_end_time: stats.messageEndTime.toString(),
      channel_message_counts: Object.fromEntries(Array.from(
        stats.channelMessageCounts, ([id, n]) => [reader.channelsById.get(id).topic,
          n.toString()])),
    },
    metadata,
    topics,
  };
}

async function main() {
  const args = parseArgs(process.argv.slice(2));
  let handle;
  try {
    handle = await fs.open(args.file, 'r');
  } catch (error) {
    usage(`${args.file}: ${error.message}`);
  }
  try {
    await zstd.isLoaded;
    let reader;
    try {
      reader = await McapIndexedReader.Initialize({
        readable: new FileHandleReadable(handle),
        decompressHandlers: {
          zstd: (buffer, size) => zstd.decompress(buffer, Number(size)),
        },
      });
    } catch (error) {
      throw new Error('not an indexed, finalised MCAP file (cut off? shimmy_repair rewrites it): ' +
        String(error && error.message ? error.message : error));
    }
    const summary = await summarise(reader, args.samples);
    process.stdout.write(JSON.stringify(summary) + '\n');
  } catch (error) {
    const reason = String(error && error.message ? error.message : error).split('\n')[0];
    process.stderr.write(`read_run: ${args.file}: ${reason}\n`);
    process.exitCode = 2;
  } finally {
    await handle.close();
  }
}

main();
