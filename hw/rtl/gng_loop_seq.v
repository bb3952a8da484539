// GNG loop sequencer (gng_loop_core's edge side): it turns one nearest-two search result of gng_kernel
// into the sample's edge work and into the kernel's marks for the next sweep, with no MMIO in between:
//   SAMPLE (op ADJ_OP_UPDATE): `result` in the kernel's RES_WIN format (winner [14:0], skipped [15],
//     second [30:16], found [31]; the low log2(N_MAX) bits of each node used). If found, not skipped and
//     winner != second, the adjacency does UPDATE(winner, second, max_age) (gng_adjacency); then the
//     winner's neighbours after the update (row a's valid entries, in entry order) go out as MARK_MOVE
//     words and the nodes the update left without edges (in task order) as MARK_KILL words, three to a
//     word with the count in [31:30] (the format of the kernel's MARK registers), one word a cycle on
//     the kernel's mark port (mark_push, mark_kill, mark_word). The moves leave as soon as row a is
//     final (the adjacency's `cycles` at ADJ_ROW_CYCLES), while its tasks still run (the kernel's fix-up
//     unit takes them as they come); the kills when the tasks are done.
//     The winner's own move is the kernel's (its pending winner). `updated` says whether the result
//     was an update (the next sweep decays).
//   READ (ADJ_OP_READ): row node_a in res_* (for the end-of-epoch edge table). CLEAR: every row empty.
//   rd_start (while idle, no command): a READ of row node_a straight to the adjacency, for
//     gng_loop_core's pipelined write-back: the row in res_* ADJ_READ_CYCLES cycles later, when the
//     adjacency takes the next (no done, no cycle count; the sequencer stays idle).
//   SPLIT (ADJ_OP_SPLIT): the adjacency's SPLIT(node_a, node_b, node_c), an insertion's edge split.
// Cycles from start to done (`cycles`): an update SEQ_UPDATE_OVERHEAD + the adjacency's UPDATE +
// SEQ_WORD_CYCLES per kill word; READ / CLEAR / SPLIT SEQ_CMD_OVERHEAD + the adjacency's; anything else SEQ_SKIP_CYCLES.
// At most DEG + 1 marks a sample (a's row, and b's dropped neighbour), so the kernel's list (LIST_MAX)
// never overflows: DEG is checked against it (and gng_loop_core checks twice that, for its late kills).
// Reset clears the registers, not the adjacency rows (block RAM): clear first.
`timescale 1ns / 1ps
`default_nettype none
`include "gng_spec.vh"

module gng_loop_seq #(
    parameter N_MAX = `GNG_N_MAX,   // nodes: a power of two, 4..2**MARK_ENTRY_BITS (checked by gng_adjacency too)
    parameter DEG = `GNG_DEG_MAX    // adjacency entries per row: 2..LIST_MAX - 1 (a sample's marks fit the kernel's list)
) (
    input  wire                         clk,
    input  wire                         rst,
    input  wire                         start,
    input  wire                         rd_start,    // a READ straight to the adjacency (idle only)
    input  wire [2:0]                   op,
    /* verilator lint_off UNUSEDSIGNAL */  // node fields wider than log2(N_MAX): the high bits are ignored
    input  wire [31:0]                  result,      // SAMPLE: the kernel's RES_WIN word
    /* verilator lint_on UNUSEDSIGNAL */
    input  wire [$clog2(N_MAX)-1:0]     node_a,      // READ: the row; SPLIT: a
    input  wire [$clog2(N_MAX)-1:0]     node_b,      // SPLIT: b
    input  wire [$clog2(N_MAX)-1:0]     node_c,      // SPLIT: c, the new node
    input  wire [`GNG_AGE_BITS-1:0]     max_age,
    output wire                         busy,
    output reg                          done,
    output reg  [15:0]                  cycles,      // start to done of the last command
    output reg                          updated,     // the last SAMPLE went to the adjacency
    output reg                          mark_push,   // the kernel's mark port: one word a cycle
    output reg                          mark_kill,
    output reg  [31:0]                  mark_word,
    output wire [DEG-1:0]               res_valid,   // READ: the row
    output wire [DEG*$clog2(N_MAX)-1:0] res_nb,
    output wire [DEG*`GNG_AGE_BITS-1:0] res_age
);
    localparam IW = $clog2(N_MAX);
    localparam AW = `GNG_AGE_BITS;
    localparam TASKS = DEG + 2;
    localparam MEB = `GNG_MARK_ENTRY_BITS;
    localparam PER = `GNG_MARKS_PER_WORD;

    generate
        if (N_MAX < 4 || N_MAX > (1 << MEB) || (N_MAX & (N_MAX - 1)) != 0) begin : g_bad_n_max
            GNG_SEQ_N_MAX_must_be_a_power_of_two_from_4_to_2_pow_MARK_ENTRY_BITS bad_parameter();
        end
        if (DEG < 2 || DEG + 1 > `GNG_LIST_MAX) begin : g_bad_deg
            GNG_SEQ_DEG_must_be_in_2_to_LIST_MAX_minus_1 bad_parameter();
        end
    endgenerate

    localparam [2:0] S_IDLE = 3'd0, S_ASTART = 3'd1, S_AWAIT = 3'd2, S_MOVE = 3'd3, S_KILL = 3'd4,
                     S_DONE = 3'd5, S_KWAIT = 3'd6;

    reg [2:0]    state;
    reg [2:0]    op_r;
    reg [IW-1:0] a_r, b_r, c_r;
    reg [AW-1:0] max_r;
    reg [DEG-1:0]      mv;        // row a's entries still to send as moves (res_nb holds their nodes)
    reg                mv_first;  // the first move cycle: row a's valid bits straight from the adjacency
    reg [TASKS-1:0]    ki;        // isolated nodes still to send as kills
    reg [TASKS*IW-1:0] ki_node;

    assign busy = (state != S_IDLE);

    wire         adj_done;
    /* verilator lint_off UNUSEDSIGNAL */  // the sequencer counts its own cycles
    wire         adj_busy;
    /* verilator lint_on UNUSEDSIGNAL */
    wire [15:0]  adj_cycles;                // an UPDATE's row a is out at ADJ_ROW_CYCLES
    wire [TASKS-1:0]    adj_iso;
    wire [TASKS*IW-1:0] adj_iso_node;
    gng_adjacency #(.N_MAX(N_MAX), .DEG(DEG)) u_adj (
        .clk(clk), .rst(rst), .start(state == S_ASTART || rd_start), .op(rd_start ? `GNG_ADJ_OP_READ : op_r),
        .node_a(rd_start ? node_a : a_r), .node_b(b_r), .node_c(c_r),
        .max_age(max_r), .busy(adj_busy), .done(adj_done), .cycles(adj_cycles),
        .res_valid(res_valid), .res_nb(res_nb), .res_age(res_age), .res_iso(adj_iso), .res_iso_node(adj_iso_node));

    // the next mark word: the lowest PER pending entries of the list being sent (moves, then kills),
    // each picked one-hot and selected by an AND-OR
    wire               on_kill = (state == S_KILL);
    reg [TASKS-1:0]    pend, rest, oh, sent;
    reg [TASKS*IW-1:0] nodes;
    reg [IW-1:0]       pick;
    reg [31:0]         word;
    reg [1:0]          count;
    integer p, j, k;
    always @* begin
        pend = on_kill ? ki : {2'b00, mv_first ? res_valid : mv};
        nodes = on_kill ? ki_node : {{(2*IW){1'b0}}, res_nb};
        rest = pend;
        sent = {TASKS{1'b0}};
        word = 32'd0;
        count = 2'd0;
        for (p = 0; p < PER; p = p + 1) begin
            pick = {IW{1'b0}};
            for (j = 0; j < TASKS; j = j + 1) begin
                oh[j] = rest[j];
                for (k = 0; k < j; k = k + 1) oh[j] = oh[j] & !rest[k];
                if (oh[j]) pick = pick | nodes[j*IW +: IW];
            end
            if (rest != 0) count = count + 2'd1;
            word[p*MEB +: IW] = pick;  // IW <= MEB: the entry's high bits stay 0
            sent = sent | oh;
            rest = rest & ~oh;
        end
        word[`GNG_MARK_COUNT_LSB +: 2] = count;
    end

    always @(posedge clk) begin
        done <= 1'b0;
        mark_push <= 1'b0;
        if (rst) begin
            state <= S_IDLE;
            cycles <= 16'd0;
            updated <= 1'b0;
            op_r <= 3'd0;
            a_r <= 0;
            b_r <= 0;
            c_r <= 0;
            max_r <= 0;
            mv <= 0;
            mv_first <= 1'b0;
            ki <= 0;
            ki_node <= 0;
            mark_kill <= 1'b0;
            mark_word <= 32'd0;
        end else begin
            if (busy) cycles <= cycles + 16'd1;
            case (state)
                S_IDLE: if (start) begin
                    cycles <= 16'd1;
                    op_r <= op;
                    max_r <= max_age;
                    if (op == `GNG_ADJ_OP_UPDATE) begin
                        a_r <= result[IW-1:0];
                        b_r <= result[`GNG_RES_SECOND_LSB +: IW];
                        updated <= result[`GNG_RES_FOUND_BIT] && !result[`GNG_RES_SKIP_BIT]
                                   && result[IW-1:0] != result[`GNG_RES_SECOND_LSB +: IW];
                        state <= (result[`GNG_RES_FOUND_BIT] && !result[`GNG_RES_SKIP_BIT]
                                  && result[IW-1:0] != result[`GNG_RES_SECOND_LSB +: IW]) ? S_ASTART : S_DONE;
                    end else begin
                        a_r <= node_a;
                        b_r <= node_b;
                        c_r <= node_c;
                        state <= (op == `GNG_ADJ_OP_READ || op == `GNG_ADJ_OP_CLEAR || op == `GNG_ADJ_OP_SPLIT)
                                 ? S_ASTART : S_DONE;
                    end
                end
                S_ASTART: state <= S_AWAIT;  // the adjacency takes the command
                S_AWAIT: if (op_r == `GNG_ADJ_OP_UPDATE) begin
                    if (adj_cycles == `GNG_ADJ_ROW_CYCLES - 1) begin  // row a out next cycle: its entries are the moves
                        mv_first <= 1'b1;
                        state <= S_MOVE;
                    end
                end else if (adj_done) begin
                    state <= S_DONE;
                end
                S_KWAIT: if (adj_done) begin  // the tasks done: the nodes left without edges
                    ki <= adj_iso;
                    ki_node <= adj_iso_node;
                    state <= S_KILL;
                end
                S_MOVE, S_KILL: if (pend == 0 || (!on_kill && (pend & ~sent) == 0)) begin
                    // the list's end (the last word, if any, leaves now)
                    if (pend != 0) begin
                        mark_push <= 1'b1;
                        mark_kill <= 1'b0;
                        mark_word <= word;
                    end
                    mv_first <= 1'b0;
                    state <= on_kill ? S_DONE : S_KWAIT;
                end else begin
                    mark_push <= 1'b1;
                    mark_kill <= on_kill;
                    mark_word <= word;
                    if (on_kill) ki <= ki & ~sent;
                    else begin
                        mv <= pend[DEG-1:0] & ~sent[DEG-1:0];
                        mv_first <= 1'b0;
                    end
                end
                default: begin  // S_DONE
                    done <= 1'b1;
                    state <= S_IDLE;
                end
            endcase
        end
    end
endmodule
